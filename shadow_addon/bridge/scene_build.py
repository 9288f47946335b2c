"""Core Scene -> Blender objects: the inverse of ``sync.py``.

Used to render the same scene with Blender's own engines (Workbench, EEVEE, Cycles) for
comparisons and benchmarks.  Meshes are created from the welded TriMesh with
``foreach_set``, the floor gets a checker material matching the G-buffer's pattern, and
lights are converted back to Blender's units (``energy = P / (4 pi^2)`` for point/spot,
``S / pi`` for a sun), so the three engines and our renderer see the same light.
"""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Matrix, Vector

from ..core.mesh import SMOOTH_ANGLE_DEG
from ..core.scene import CHECKER_COLORS


def mesh_data(name: str, positions: np.ndarray, triangles: np.ndarray) -> bpy.types.Mesh:
    """A Mesh datablock from triangles (``foreach_set``), shaded with the G-buffer's crease rule."""
    me = bpy.data.meshes.new(name)
    nv, nt = len(positions), len(triangles)
    me.vertices.add(nv)
    me.vertices.foreach_set("co", np.asarray(positions, np.float32).ravel())
    me.loops.add(nt * 3)
    me.loops.foreach_set("vertex_index", np.asarray(triangles, np.int32).ravel())
    me.polygons.add(nt)
    me.polygons.foreach_set("loop_start", np.arange(0, nt * 3, 3, dtype=np.int32))
    me.update(calc_edges=True)
    me.validate(clean_customdata=False)
    # smooth unless the surface creases, like the core's corner normals
    me.shade_smooth()
    try:
        me.set_sharp_from_angle(angle=np.radians(SMOOTH_ANGLE_DEG))
    except AttributeError:  # pragma: no cover - older Blender
        pass
    return me


def material(name: str, color, checker: float = 0.0, dark=CHECKER_COLORS[1]) -> bpy.types.Material:
    """A rough diffuse material; with ``checker`` > 0 the core's checker of that square size.

    Blender's Checker Texture gives Color1 where floor(x) + floor(y) (+ floor(z), 0 on the
    floor) is odd: the G-buffer's dark cells (``tests/test_scene_build.py`` checks it in Cycles).
    """
    mat = bpy.data.materials.new(name)
    mat.diffuse_color = (*color, 1.0)  # Workbench's material colour
    if mat.node_tree is None:  # Blender 4.x: nodes are opt-in (5.0 always has them; use_nodes is deprecated)
        mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    bsdf = next((n for n in nodes if n.type == "BSDF_PRINCIPLED"), None)
    if bsdf is None:
        return mat
    bsdf.inputs["Roughness"].default_value = 1.0
    for key in ("Specular IOR Level", "Specular"):
        if key in bsdf.inputs:
            bsdf.inputs[key].default_value = 0.0
    if checker > 0:
        coords = nodes.new("ShaderNodeTexCoord")
        tex = nodes.new("ShaderNodeTexChecker")
        tex.inputs["Scale"].default_value = 1.0 / checker  # one square = 1 / scale units
        tex.inputs["Color1"].default_value = (*dark, 1.0)
        tex.inputs["Color2"].default_value = (*color, 1.0)
        links.new(coords.outputs["Object"], tex.inputs["Vector"])
        links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    else:
        bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    return mat


def light_object(light, name: str) -> bpy.types.Object:
    """A Blender light object from a core Light (inverse of ``sync.light_from_blender``); not linked."""
    kind = {"sun": "SUN", "point": "POINT", "spot": "SPOT", "area": "AREA"}[light.type]
    data = bpy.data.lights.new(name, kind)
    data.color = light.color.tolist()
    data.use_shadow = bool(light.cast_shadow)
    if light.type == "sun":
        data.energy = float(light.energy * np.pi)
        data.angle = float(2.0 * np.arctan(light.radius))
    elif light.type == "area":
        data.energy = float(light.energy * np.pi**2)
        data.shape = light.shape
        data.size = float(light.size[0])
        data.size_y = float(light.size[1])
    else:
        data.energy = float(light.energy * 4.0 * np.pi**2)
        data.shadow_soft_size = float(light.radius)
    if light.type == "spot":
        data.spot_size = float(light.spot_angle)
        data.spot_blend = float(light.spot_blend)
    ob = bpy.data.objects.new(name, data)
    rot = Vector(light.direction.tolist()).to_track_quat("-Z", "Y").to_matrix().to_4x4()
    ob.matrix_world = Matrix.Translation(Vector(light.position.tolist())) @ rot  # local -Z along direction
    return ob


def world(name: str, color) -> bpy.types.World:
    """A world whose constant Background (strength 1) is ``color``: the core scene's ambient term."""
    w = bpy.data.worlds.new(name)
    w.color = tuple(float(c) for c in color)
    if w.node_tree is None:  # Blender 4.x: nodes are opt-in
        w.use_nodes = True
    bg = next((n for n in w.node_tree.nodes if n.type == "BACKGROUND"), None)
    if bg is not None:
        bg.inputs["Color"].default_value = (*(float(c) for c in color), 1.0)
        bg.inputs["Strength"].default_value = 1.0
    return w


def camera_object(camera, width: int, height: int, name: str) -> bpy.types.Object:
    """A Blender camera matching a core CameraSpec at this aspect (vertical fov, clip planes); not linked."""
    data = bpy.data.cameras.new(name)
    proj = camera.view(width, height).proj_matrix
    data.sensor_fit = "VERTICAL"  # the core's fov is vertical whatever the aspect
    data.angle_y = float(2.0 * np.arctan(1.0 / proj[1, 1]))
    data.clip_start = float(proj[2, 3] / (proj[2, 2] - 1.0))
    data.clip_end = float(proj[2, 3] / (proj[2, 2] + 1.0))
    ob = bpy.data.objects.new(name, data)
    ob.matrix_world = Matrix(np.linalg.inv(camera.view_matrix).tolist())
    return ob


def scatter_instances(host, proto, size: float, side: int) -> None:
    """Give ``host`` a geometry-nodes modifier that puts an instance of ``proto`` on each point of a
    ``side`` x ``side`` grid ``size`` across (Instance on Points): the scatter users build, whose instances the
    depsgraph hands over as one object per instance sharing one mesh."""
    ng = bpy.data.node_groups.new("scatter", "GeometryNodeTree")
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    out, grid = ng.nodes.new("NodeGroupOutput"), ng.nodes.new("GeometryNodeMeshGrid")
    grid.inputs["Size X"].default_value = grid.inputs["Size Y"].default_value = size
    grid.inputs["Vertices X"].default_value = grid.inputs["Vertices Y"].default_value = side
    inst, info = ng.nodes.new("GeometryNodeInstanceOnPoints"), ng.nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = proto
    ng.links.new(grid.outputs["Mesh"], inst.inputs["Points"])
    ng.links.new(info.outputs["Geometry"], inst.inputs["Instance"])
    ng.links.new(inst.outputs["Instances"], out.inputs["Geometry"])
    host.modifiers.new("scatter", "NODES").node_group = ng


def build(scene, bl_scene: bpy.types.Scene, width: int, height: int, prefix: str = "stk_") -> dict:
    """Create the objects of ``scene`` in ``bl_scene``; return ``{'objects', 'lights', 'camera'}``."""
    made = {"objects": [], "lights": [], "camera": None}
    for i, obj in enumerate(scene.objects):
        name = f"{prefix}{obj.mesh.name}"
        me = mesh_data(name, obj.mesh.positions, obj.mesh.triangles)
        color = obj.checker_colors[0] if obj.checker > 0 else obj.color
        me.materials.append(material(f"{name}_{i}", color, obj.checker, obj.checker_colors[1]))
        ob = bpy.data.objects.new(name, me)
        ob.matrix_world = Matrix(obj.matrix.tolist())
        ob.color = (*color, 1.0)
        bl_scene.collection.objects.link(ob)
        made["objects"].append(ob)
    for i, light in enumerate(scene.lights):
        ob = light_object(light, f"{prefix}light{i}")
        bl_scene.collection.objects.link(ob)
        made["lights"].append(ob)
    cam = camera_object(scene.camera, width, height, f"{prefix}camera")
    bl_scene.collection.objects.link(cam)
    bl_scene.camera = cam
    made["camera"] = cam
    bl_scene.render.resolution_x, bl_scene.render.resolution_y = width, height
    bl_scene.render.resolution_percentage = 100
    return made


def remove(made: dict) -> None:
    """Delete what :func:`build` created (meshes, materials, lights, camera data)."""
    for ob in [*made["objects"], *made["lights"], made["camera"]]:
        if ob is None:
            continue
        data = ob.data
        mats = list(getattr(data, "materials", []))
        bpy.data.objects.remove(ob)
        if isinstance(data, bpy.types.Mesh):
            bpy.data.meshes.remove(data)
            for m in mats:
                if m is not None and m.users == 0:
                    bpy.data.materials.remove(m)
        elif isinstance(data, bpy.types.Light):
            bpy.data.lights.remove(data)
        elif isinstance(data, bpy.types.Camera):
            bpy.data.cameras.remove(data)
