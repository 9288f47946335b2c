"""Blender scene -> core Scene: mesh objects (evaluated, modifiers applied), lights, camera.

Meshes are read through the evaluated depsgraph with ``foreach_get`` (see
:func:`shadow_addon.core.mesh.from_blender_object`); lights are converted from Blender's
radiometric units to the core's lighting model (``docs/ARCHITECTURE.md``):

- point and spot lights: Blender's power P [W] radiates I = P / (4 pi) W/sr, and a diffuse
  surface reflects albedo / pi of the irradiance I cos(theta) / d^2; the core computes
  ``albedo * energy * cos(theta) / d^2``, so ``energy = P / (4 pi^2)``;
- sun: strength S [W/m^2] is the irradiance, reflected as albedo / pi, so ``energy = S / pi``.
"""

from __future__ import annotations

import numpy as np

from ..core.mesh import from_blender_object
from ..core.scene import CameraSpec, Light, Scene, SceneObject


def _matrix(m) -> np.ndarray:
    return np.array([list(row) for row in m], dtype=np.float64)


def light_from_blender(obj) -> Light | None:
    data = obj.data
    mw = _matrix(obj.matrix_world)
    direction = -mw[:3, 2]  # Blender lights shine along their local -Z
    color = np.array(data.color[:3], dtype=np.float64)
    if data.type == "SUN":
        return Light(
            "sun", mw[:3, 3], direction, color, float(data.energy) / np.pi, radius=float(np.tan(data.angle / 2))
        )
    if data.type in ("POINT", "SPOT"):
        energy = float(data.energy) / (4.0 * np.pi**2)
        radius = float(getattr(data, "shadow_soft_size", 0.0))
        if data.type == "SPOT":
            return Light(
                "spot",
                mw[:3, 3],
                direction,
                color,
                energy,
                spot_angle=float(data.spot_size),
                spot_blend=float(data.spot_blend),
                radius=radius,
            )
        return Light("point", mw[:3, 3], direction, color, energy, radius=radius)
    return None  # area lights are not supported by the real-time techniques


def camera_from_blender(cam_obj, depsgraph, width: int, height: int) -> CameraSpec:
    view = np.linalg.inv(_matrix(cam_obj.matrix_world))
    proj = _matrix(cam_obj.calc_matrix_camera(depsgraph, x=width, y=height))
    return CameraSpec(view_matrix=view, proj_matrix=proj)


def scene_from_blender(bl_scene, depsgraph, width: int | None = None, height: int | None = None, objects=None) -> Scene:
    """A core Scene of ``bl_scene``'s visible mesh objects, lights and active camera.

    ``objects`` restricts the meshes (default: every visible mesh object).  The placement
    frame (center, radius) is the bounding box of the meshes, for the techniques' defaults.
    """
    r = bl_scene.render
    width = width or int(r.resolution_x * r.resolution_percentage / 100)
    height = height or int(r.resolution_y * r.resolution_percentage / 100)
    scene_objects, lights = [], []
    pool = objects if objects is not None else [o for o in bl_scene.objects if o.visible_get()]
    for obj in pool:
        if obj.type == "MESH":
            mesh = from_blender_object(obj, depsgraph)
            if mesh is not None:
                color = np.array(obj.color[:3]) if tuple(obj.color[:3]) != (1.0, 1.0, 1.0) else np.array([0.8] * 3)
                scene_objects.append(SceneObject(mesh, _matrix(obj.matrix_world), color=color))
        elif obj.type == "LIGHT":
            light = light_from_blender(obj)
            if light is not None:
                lights.append(light)
    camera = None
    if bl_scene.camera is not None:
        camera = camera_from_blender(bl_scene.camera, depsgraph, width, height)
    scene = Scene(objects=scene_objects, lights=lights, camera=camera)
    if scene_objects:
        lo, hi = scene.world_bounds()
        scene.center = (lo + hi) / 2.0
        scene.radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-6)
    return scene
