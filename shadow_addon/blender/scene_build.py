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
from mathutils import Matrix


def _mesh_data(name: str, mesh) -> bpy.types.Mesh:
    me = bpy.data.meshes.new(name)
    nv, nt = len(mesh.positions), len(mesh.triangles)
    me.vertices.add(nv)
    me.vertices.foreach_set("co", mesh.positions.astype(np.float32).ravel())
    me.loops.add(nt * 3)
    me.loops.foreach_set("vertex_index", mesh.triangles.astype(np.int32).ravel())
    me.polygons.add(nt)
    me.polygons.foreach_set("loop_start", np.arange(0, nt * 3, 3, dtype=np.int32))
    me.update(calc_edges=True)
    me.validate(clean_customdata=False)
    # shade with the same crease rule as the G-buffer: smooth unless the surface creases
    me.shade_smooth()
    try:
        me.set_sharp_from_angle(angle=np.radians(30.0))
    except AttributeError:  # pragma: no cover - older Blender
        pass
    return me


def _material(name: str, color, checker: float = 0.0, dark=(0.18, 0.18, 0.2)) -> bpy.types.Material:
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    bsdf = nodes.get("Principled BSDF")
    bsdf.inputs["Roughness"].default_value = 1.0
    for key in ("Specular IOR Level", "Specular"):
        if key in bsdf.inputs:
            bsdf.inputs[key].default_value = 0.0
    mat.diffuse_color = (*color, 1.0)  # Workbench's material colour
    if checker > 0:
        coords = nodes.new("ShaderNodeTexCoord")
        tex = nodes.new("ShaderNodeTexChecker")
        tex.inputs["Scale"].default_value = 1.0 / checker
        # Blender's checker: colour 2 where floor(x) + floor(y) is even (z = 0 here), as our 'light' cells
        tex.inputs["Color1"].default_value = (*dark, 1.0)
        tex.inputs["Color2"].default_value = (*color, 1.0)
        links.new(coords.outputs["Object"], tex.inputs["Vector"])
        links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    else:
        bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    return mat


def build(scene, bl_scene: bpy.types.Scene, width: int, height: int, prefix: str = "stk_") -> dict:
    """Create the objects of ``scene`` in ``bl_scene``; return ``{'objects', 'lights', 'camera'}``."""
    made = {"objects": [], "lights": [], "camera": None}
    for i, obj in enumerate(scene.objects):
        me = _mesh_data(f"{prefix}{obj.mesh.name}", obj.mesh)
        color = obj.checker_colors[0] if obj.checker > 0 else obj.color
        me.materials.append(_material(f"{prefix}{obj.mesh.name}_{i}", color, obj.checker, obj.checker_colors[1]))
        ob = bpy.data.objects.new(f"{prefix}{obj.mesh.name}", me)
        ob.matrix_world = Matrix(obj.matrix.tolist())
        ob.color = (*color, 1.0)
        bl_scene.collection.objects.link(ob)
        made["objects"].append(ob)
    for i, light in enumerate(scene.lights):
        kind = {"sun": "SUN", "point": "POINT", "spot": "SPOT"}[light.type]
        data = bpy.data.lights.new(f"{prefix}light{i}", kind)
        data.color = light.color.tolist()
        if light.type == "sun":
            data.energy = light.energy * np.pi
            data.angle = 2.0 * np.arctan(light.radius) if light.radius > 0 else 0.0
        else:
            data.energy = light.energy * 4.0 * np.pi**2
            data.shadow_soft_size = light.radius
        if light.type == "spot":
            data.spot_size = light.spot_angle
            data.spot_blend = light.spot_blend
        ob = bpy.data.objects.new(f"{prefix}light{i}", data)
        ob.matrix_world = _light_matrix(light)
        bl_scene.collection.objects.link(ob)
        made["lights"].append(ob)
    cam_data = bpy.data.cameras.new(f"{prefix}camera")
    proj = scene.camera.view(width, height).proj_matrix
    cam_data.sensor_fit = "VERTICAL"
    cam_data.angle_y = float(2.0 * np.arctan(1.0 / proj[1, 1]))
    near = proj[2, 3] / (proj[2, 2] - 1.0)
    far = proj[2, 3] / (proj[2, 2] + 1.0)
    cam_data.clip_start, cam_data.clip_end = float(near), float(far)
    cam = bpy.data.objects.new(f"{prefix}camera", cam_data)
    cam.matrix_world = Matrix(np.linalg.inv(scene.camera.view_matrix).tolist())
    bl_scene.collection.objects.link(cam)
    bl_scene.camera = cam
    made["camera"] = cam
    bl_scene.render.resolution_x, bl_scene.render.resolution_y = width, height
    bl_scene.render.resolution_percentage = 100
    return made


def _light_matrix(light) -> Matrix:
    """A light object's world matrix: at its position, local -Z along its direction."""
    z = -light.direction
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, light.position
    return Matrix(m.tolist())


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
