"""Blender scenes built the way users build them, for the tests, the README's pictures and benchmarks.

:func:`user_scene` puts into the current Blender scene what a user's scene has and a toy one
does not: materials of four kinds (a constant Base Color, an image texture, a node the toolkit
does not read, none), Subdivision and Array modifiers, a linked duplicate, a collection
instance, geometry-nodes instances and a hidden object.  Objects stand in a row, so none covers
another on screen (tests measure each object's pixels).
"""

from __future__ import annotations

import bpy
import numpy as np

W, H = 240, 160
"""The camera's resolution :func:`camera` sets."""


def link(scene, obj, collection=None):
    (collection or scene.collection).objects.link(obj)
    return obj


def material(name, base, viewport=None):
    m = bpy.data.materials.new(name)
    m.diffuse_color = (*(viewport or base), 1.0)
    if m.node_tree is None:  # Blender 4.x
        m.use_nodes = True
    bsdf = next(n for n in m.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Base Color"].default_value = (*base, 1.0)
    return m


def mesh_object(scene, name, maker, location, material=None, **kw):
    maker(location=location, **kw)
    obj = bpy.context.active_object
    obj.name = name
    if material is not None:
        obj.data.materials.append(material)
    return obj


def camera(scene, location, target=(0.0, 0.0, 0.0), lens=35.0):
    from mathutils import Vector

    cam = link(scene, bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam")))
    cam.data.lens = lens
    cam.location = location
    cam.rotation_euler = (Vector(target) - Vector(location)).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = W, H, 100
    return cam


def user_scene(scene):
    """Materials of four kinds, modifiers, a collection instance, geometry-nodes instances, a linked
    duplicate and a hidden object, laid out in a row so no object covers another."""
    expected = {}  # object name -> linear albedo (None: checked separately)
    blue = material("Blue", (0.1, 0.3, 0.8))
    suz = mesh_object(scene, "Suzanne", bpy.ops.mesh.primitive_monkey_add, (-4.5, 0, 1), blue, size=1.4)
    suz.modifiers.new("sub", "SUBSURF").levels = 1
    expected["Suzanne"] = (0.1, 0.3, 0.8)
    twin = suz.copy()  # linked duplicate: same mesh datablock, own modifiers (copied)
    twin.name = "Twin"
    twin.location = (-2.2, 0, 1)
    link(scene, twin)
    expected["Twin"] = (0.1, 0.3, 0.8)
    green = material("Green", (0.2, 0.7, 0.25), viewport=(0.5, 0.5, 0.5))  # node colour wins
    cyl = mesh_object(
        scene, "Cylinder", bpy.ops.mesh.primitive_cylinder_add, (0.0, -0.6, 0.4), green, radius=0.3, depth=0.8
    )
    arr = cyl.modifiers.new("arr", "ARRAY")
    arr.count, arr.relative_offset_displace = 3, (0.0, 2.0, 0.0)
    expected["Cylinder"] = (0.2, 0.7, 0.25)
    expected["Plane"] = _textured_plane(scene)
    expected["Ico"] = _collection_instance(scene)
    expected["Grid"] = _scattered_cubes(scene)
    hidden = mesh_object(scene, "Hidden", bpy.ops.mesh.primitive_cube_add, (0.0, 0.0, 1.0), size=5.0)
    hidden.hide_render = True  # a huge cube in front of everything: must not be drawn
    sun = link(scene, bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN")))
    sun.rotation_euler = (np.radians(40), 0, np.radians(30))
    camera(scene, (0.0, -14.0, 1.3), target=(0.0, 0.0, 1.2), lens=42.0)
    return expected


def _textured_plane(scene):
    """A plane with an image texture: 2x1 texels, left red, right blue, sampled Closest, UVs 0..1 (its albedo is
    checked separately: None)."""
    img = bpy.data.images.new("LeftRight", 2, 1, alpha=True)
    img.colorspace_settings.name = "sRGB"  # before the pixels: a colour space change regenerates them
    img.pixels.foreach_set(np.array([0.8, 0.1, 0.1, 1.0, 0.1, 0.1, 0.8, 1.0], np.float32))
    img.pack()  # keep the pixels with the file, as a user's packed image
    tex_mat = material("Textured", (1.0, 1.0, 1.0), viewport=(0.3, 0.3, 0.3))
    tex = tex_mat.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = img, "Closest"
    bsdf = next(n for n in tex_mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    tex_mat.node_tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    plane = mesh_object(scene, "Plane", bpy.ops.mesh.primitive_plane_add, (2.2, 0, 1), tex_mat, size=1.6)
    plane.rotation_euler = (np.radians(90), 0, 0)  # facing -Y, the camera
    return None


def _collection_instance(scene):
    """A collection instance of an icosphere whose material the reader does not understand: its viewport colour."""
    import bmesh  # bpy is imported: bmesh exists

    coll = bpy.data.collections.new("Holder")
    scene.collection.children.link(coll)
    odd = bpy.data.materials.new("Odd")
    odd.diffuse_color = (0.9, 0.5, 0.1, 1.0)
    if odd.node_tree is None:
        odd.use_nodes = True
    noise = odd.node_tree.nodes.new("ShaderNodeTexNoise")
    bsdf = next(n for n in odd.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    odd.node_tree.links.new(noise.outputs["Color"], bsdf.inputs["Base Color"])
    ico = bpy.data.objects.new("Ico", bpy.data.meshes.new("IcoMesh"))
    bm = bmesh.new()
    bmesh.ops.create_icosphere(bm, subdivisions=2, radius=0.6)
    bm.to_mesh(ico.data)
    bm.free()
    ico.data.materials.append(odd)
    coll.objects.link(ico)
    coll.hide_render = False
    scene.view_layers[0].layer_collection.children["Holder"].exclude = True  # only its instance shows
    inst = link(scene, bpy.data.objects.new("IcoInstance", None))
    inst.instance_type, inst.instance_collection, inst.location = "COLLECTION", coll, (4.6, 0, 1)
    return (0.9, 0.5, 0.1)


def _scattered_cubes(scene):
    """Geometry nodes: a small grid of points, a cube on each (no material: the object colour)."""
    import bmesh  # bpy is imported: bmesh exists

    cube = bpy.data.objects.new("Cube", bpy.data.meshes.new("CubeMesh"))
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=0.35)
    bm.to_mesh(cube.data)
    bm.free()
    grid = mesh_object(
        scene, "Grid", bpy.ops.mesh.primitive_grid_add, (0.0, 0.0, 2.3), x_subdivisions=2, y_subdivisions=2
    )
    grid.scale = (0.45, 0.45, 1.0)
    grid.color = (0.2, 0.9, 0.3, 1.0)
    ng = bpy.data.node_groups.new("Scatter", "GeometryNodeTree")
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gi, go = ng.nodes.new("NodeGroupInput"), ng.nodes.new("NodeGroupOutput")
    iop, info = ng.nodes.new("GeometryNodeInstanceOnPoints"), ng.nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = cube
    ng.links.new(gi.outputs[0], iop.inputs["Points"])
    ng.links.new(info.outputs["Geometry"], iop.inputs["Instance"])
    ng.links.new(iop.outputs[0], go.inputs[0])
    grid.modifiers.new("gn", "NODES").node_group = ng
    return (0.2, 0.9, 0.3)
