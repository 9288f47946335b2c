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

from collections import Counter

import numpy as np

from ..core.mesh import TriMesh, from_blender_object
from ..core.scene import CameraSpec, Light, Scene, SceneObject


def matrix_np(m) -> np.ndarray:
    """A mathutils Matrix as a float64 numpy array (row-major, as printed)."""
    return np.array([list(row) for row in m], dtype=np.float64)


def light_from_blender(obj) -> Light | None:
    data = obj.data
    mw = matrix_np(obj.matrix_world)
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
    view = np.linalg.inv(matrix_np(cam_obj.matrix_world))
    proj = matrix_np(cam_obj.calc_matrix_camera(depsgraph, x=width, y=height))
    return CameraSpec(view_matrix=view, proj_matrix=proj)


def _is_floor_mesh(mesh: TriMesh) -> float:
    """Side of the square if ``mesh`` is the toolkit's floor (two triangles, flat square at z = 0), else 0."""
    if len(mesh.triangles) != 2 or len(mesh.positions) != 4:
        return 0.0
    lo, hi = mesh.bounds
    side = hi - lo
    if abs(side[2]) > 1e-9 or abs(side[0] - side[1]) > 1e-6 * max(side[0], 1e-9):
        return 0.0
    if np.abs((lo + hi)[:2]).max() > 1e-6 * max(side[0], 1e-9):
        return 0.0
    return float(side[0])


def read_mesh(obj, depsgraph) -> TriMesh | None:
    """The object's evaluated mesh; a checker-floor plane is marked as the floor (``is_floor``)."""
    mesh = from_blender_object(obj, depsgraph)
    if mesh is not None and getattr(obj.original, "shadow_toolkit_checker", 0.0) > 0.0:
        size = _is_floor_mesh(mesh)
        if size > 0.0:
            mesh.source.update(type="floor", size=size)
    return mesh


class SceneSync:
    """Meshes read from Blender, kept until the depsgraph says their object changed.

    The overlay redraws on every mouse move; reading, welding and hashing an unchanged
    mesh each time would dominate the frame.  ``mark`` (from a ``depsgraph_update_post``
    handler) flags objects whose geometry changed; :meth:`mesh` re-reads only those.  A
    mesh kept here keeps its ``TriMesh`` identity, so its content key and every GPU batch
    built from it stay cached too.  ``stats['mesh_reads']`` counts reads.
    """

    def __init__(self):
        self._meshes: dict[str, TriMesh | None] = {}
        self._dirty: set[str] = set()
        self._all_dirty = False
        self.stats: Counter = Counter()

    def mark(self, names) -> None:
        self._dirty.update(names)

    def mark_all(self) -> None:
        self._all_dirty = True

    def clear(self) -> None:
        self._meshes.clear()
        self._dirty.clear()
        self._all_dirty = False

    def mesh(self, obj, depsgraph) -> TriMesh | None:
        name = obj.name
        if self._all_dirty:
            self._meshes.clear()
            self._dirty.clear()
            self._all_dirty = False
        if name in self._dirty or name not in self._meshes:
            self._dirty.discard(name)
            self._meshes[name] = read_mesh(obj, depsgraph)
            self.stats["mesh_reads"] += 1
        return self._meshes[name]

    def prune(self, keep: set[str]) -> None:
        """Forget objects not seen in the last scene (deleted, hidden, renamed)."""
        for name in list(self._meshes):
            if name not in keep:
                del self._meshes[name]

    def __len__(self):
        return len(self._meshes)


def _uses(obj) -> bool:
    """The light's "take part" switch, read on the original (the user's data, current even before re-evaluation)."""
    return bool(getattr(obj.original, "shadow_toolkit_use", True))


def _evaluated(obj, depsgraph):
    return obj if obj.is_evaluated else obj.evaluated_get(depsgraph)


class SceneTooLarge(ValueError):
    """The scene has more triangles than the caller's limit (checked before any mesh is read)."""


def evaluated_triangles(obj) -> int:
    """Triangles of an evaluated mesh object without triangulating: loops - 2 * polygons."""
    me = obj.data
    return len(me.loops) - 2 * len(me.polygons) if me is not None else 0


def scene_from_blender(
    bl_scene,
    depsgraph,
    width: int | None = None,
    height: int | None = None,
    objects=None,
    cache=None,
    max_triangles: int | None = None,
) -> Scene:
    """A core Scene of ``bl_scene``'s visible mesh objects, lights and active camera.

    Everything is read from the depsgraph's evaluated objects (modifiers, animation and
    drivers applied: a render depsgraph of frame 2 gives frame 2's placement).
    ``objects`` restricts the objects (default: every object the depsgraph shows);
    ``cache`` (a :class:`SceneSync`) reuses meshes that did not change.  Lights whose
    ``shadow_toolkit_use`` is off are left out.  With ``max_triangles``, a scene above it
    raises :class:`SceneTooLarge` before any mesh is read (so a million-triangle mesh
    costs nothing).  The placement frame (center, radius) is the bounding box of the
    meshes, for the techniques' defaults.
    """
    r = bl_scene.render
    width = width or int(r.resolution_x * r.resolution_percentage / 100)
    height = height or int(r.resolution_y * r.resolution_percentage / 100)
    scene_objects_, lights, seen = [], [], set()
    pool = [_evaluated(o, depsgraph) for o in objects] if objects is not None else list(depsgraph.objects)
    if max_triangles is not None:
        total = sum(evaluated_triangles(o) for o in pool if o.type == "MESH")
        if total > max_triangles:
            raise SceneTooLarge(f"{total:,} triangles is above the triangle limit ({max_triangles:,})")
    for obj in pool:
        if obj.type == "MESH":
            mesh = cache.mesh(obj, depsgraph) if cache is not None else read_mesh(obj, depsgraph)
            seen.add(obj.name)
            if mesh is not None:
                color = np.array(obj.color[:3]) if tuple(obj.color[:3]) != (1.0, 1.0, 1.0) else np.array([0.8] * 3)
                checker = float(getattr(obj.original, "shadow_toolkit_checker", 0.0))
                scene_objects_.append(SceneObject(mesh, matrix_np(obj.matrix_world), color=color, checker=checker))
        elif obj.type == "LIGHT" and _uses(obj):
            light = light_from_blender(obj)
            if light is not None:
                lights.append(light)
    if cache is not None and objects is None:
        cache.prune(seen)
    camera = None
    if bl_scene.camera is not None:
        camera = camera_from_blender(_evaluated(bl_scene.camera, depsgraph), depsgraph, width, height)
    scene = Scene(objects=scene_objects_, lights=lights, camera=camera)
    if scene_objects_:
        # frame the meshes, not the floor (as the command line's scenes are framed)
        lo, hi = scene.world_bounds(include_floor=all(o.is_floor for o in scene_objects_))
        scene.center = (lo + hi) / 2.0
        scene.radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-6)
    return scene


def triangle_count(scene: Scene) -> int:
    return int(sum(len(o.mesh.triangles) for o in scene.objects))


class ReportCache:
    """Manifold reports of objects, kept until the depsgraph says the object's geometry changed.

    The panel shows the active object's report; computing it (welding, edge sort) in
    every ``draw()`` would stall the interface on big meshes, so it is computed once per
    change and, above the triangle limit, only on request (``Compute Mesh Report``).
    """

    def __init__(self):
        self._reports: dict[str, object] = {}
        self.stats: Counter = Counter()

    def mark(self, names) -> None:
        for name in names:
            self._reports.pop(name, None)

    def forget(self, name: str) -> None:
        self._reports.pop(name, None)

    def clear(self) -> None:
        self._reports.clear()

    def cached(self, name: str):
        """The cached report, or ``...`` (Ellipsis) when there is none yet."""
        return self._reports.get(name, ...)

    def get(self, obj, depsgraph, compute: bool = True):
        """The object's report (None: no triangles); computed now if missing and ``compute``."""
        report = self._reports.get(obj.name, ...)
        if report is ... and compute:
            mesh = read_mesh(obj, depsgraph)
            report = mesh.report if mesh is not None else None
            self._reports[obj.name] = report
            self.stats["reports_computed"] += 1
        return None if report is ... else report
