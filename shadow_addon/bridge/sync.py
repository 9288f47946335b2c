"""Blender scene -> core Scene: what the user's scene shows, read from the evaluated depsgraph.

- **Instances**: every mesh the depsgraph's ``object_instances`` yields (objects, collection
  instances, geometry-nodes and particle instances, vertex/face instancing, linked
  duplicates).  Meshes are read once per distinct evaluated mesh (instances of one mesh
  share one :class:`TriMesh`, hence one GPU upload) with ``foreach_get``: welded positions,
  Blender's own corner normals (flat, smooth, sharp edges, Smooth by Angle, custom
  normals), the active UV map and the triangles' material indices.
- **Materials** (:func:`.materials.material_from_blender`): a Principled (or Diffuse) BSDF's Base Color
  when it is a constant, an Image Texture feeding it (sampled with the active UV map,
  sRGB-decoded), else the material's viewport display colour, with one warning naming the
  material; the object colour where an object has no material; the toolkit's checker for a
  checker floor.
- **Lights** (:func:`light_from_blender`), converted from Blender's radiometric units to the
  core's lighting model (``docs/ARCHITECTURE.md``):

  - point and spot lights: Blender's power P [W] radiates I = P / (4 pi) W/sr, and a diffuse
    surface reflects albedo / pi of the irradiance I cos(theta) / d^2; the core computes
    ``albedo * energy * cos(theta) / d^2``, so ``energy = P / (4 pi^2)``;
  - sun: strength S [W/m^2] is the irradiance, reflected as albedo / pi, so ``energy = S / pi``;
  - area: a one-sided Lambertian emitter of power P has intensity P cos(theta_e) / pi about
    its normal, so ``energy = P / pi^2`` and the composite adds the ``cos(theta_e)`` falloff;
    shadows are cast from its centre (softened by PCSS from its size).

  A light whose Blender "Shadow" switch is off lights but casts nothing.
- **World**: a constant Background colour x strength is the ambient term and the background.
- **What is shown**: renders leave out ``hide_render`` objects and holdouts (objects and
  collections); the overlay passes a ``visible`` test (``visible_get``, local view).
  Collections excluded from the view layer are not in its depsgraph at all.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from ..core import budget
from ..core.mesh import TriMesh, weld
from ..core.scene import CameraSpec, Image, Light, Material, Scene, SceneObject
from .materials import material_from_blender

DEFAULT_COLOR = (0.8, 0.8, 0.8)
"""Albedo of an object with neither a material nor an object colour of its own."""


def matrix_np(m) -> np.ndarray:
    """A mathutils Matrix as a float64 numpy array (row-major, as printed): through its buffer, about
    ten times faster than row by row (2,000 instances: 2 ms instead of 17 ms)."""
    return np.array(m, dtype=np.float64)


# -- lights ---------------------------------------------------------------------------------------


def light_from_blender(obj, matrix=None) -> Light | None:
    """A core :class:`Light` of a Blender light object (``matrix``: its world matrix, e.g. an instance's)."""
    data = obj.data
    mw = matrix_np(obj.matrix_world) if matrix is None else np.asarray(matrix, dtype=np.float64)
    direction = -mw[:3, 2]  # Blender lights shine along their local -Z
    color = np.array(data.color[:3], dtype=np.float64)
    casts = bool(getattr(data, "use_shadow", True))

    def light(kind: str, energy: float, **extra) -> Light:
        return Light(kind, mw[:3, 3], direction, color, energy, cast_shadow=casts, **extra)

    if data.type == "SUN":
        return light("sun", float(data.energy) / np.pi, radius=float(np.tan(data.angle / 2)))
    if data.type in ("POINT", "SPOT"):
        energy = float(data.energy) / (4.0 * np.pi**2)
        radius = float(getattr(data, "shadow_soft_size", 0.0))
        soft = bool(getattr(data, "use_soft_falloff", False))  # Blender 4.0+, on by default
        cone = (
            {"spot_angle": float(data.spot_size), "spot_blend": float(data.spot_blend)} if data.type == "SPOT" else {}
        )
        return light(data.type.lower(), energy, radius=radius, soft_falloff=soft, **cone)
    if data.type == "AREA":
        sx, sy = np.linalg.norm(mw[:3, 0]), np.linalg.norm(mw[:3, 1])  # the object's scale stretches the shape
        shape = str(data.shape)
        w = float(data.size) * sx
        h = (float(data.size_y) if shape in ("RECTANGLE", "ELLIPSE") else float(data.size)) * sy
        tangent = mw[:3, 0] / max(sx, 1e-30)
        return light(
            "area", float(data.energy) / np.pi**2, radius=0.5 * max(w, h), shape=shape, size=(w, h), tangent=tangent
        )
    return None


def camera_from_blender(cam_obj, depsgraph, width: int, height: int) -> CameraSpec:
    view = np.linalg.inv(matrix_np(cam_obj.matrix_world))
    proj = matrix_np(cam_obj.calc_matrix_camera(depsgraph, x=width, y=height))
    return CameraSpec(view_matrix=view, proj_matrix=proj)


def world_from_blender(bl_scene) -> tuple[np.ndarray | None, list[str]]:
    """The world's constant Background colour x strength (linear), or None without a world."""
    world = bl_scene.world
    if world is None:
        return None, []
    nt = world.node_tree
    if nt is not None:
        out = next((n for n in nt.nodes if n.type == "OUTPUT_WORLD" and n.is_active_output), None)
        out = out or next((n for n in nt.nodes if n.type == "OUTPUT_WORLD"), None)
        link = out.inputs["Surface"].links[0] if out is not None and out.inputs["Surface"].links else None
        node = link.from_node if link is not None else None
        if node is not None and node.type == "BACKGROUND":
            col, strength = node.inputs["Color"], node.inputs["Strength"]
            if not col.is_linked and not strength.is_linked:
                return np.array(col.default_value[:3], dtype=np.float64) * float(strength.default_value), []
        if node is not None:
            return np.array(world.color[:3], dtype=np.float64), [
                f"world {world.name!r}: its background is not a constant colour; using its viewport colour"
            ]
    return np.array(world.color[:3], dtype=np.float64), []


# -- meshes -----------------------------------------------------------------------------------------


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


class IncompleteMesh(RuntimeError):
    """An evaluated mesh whose corner layers are shorter than its corners (seen in a render depsgraph that
    Persistent Data kept after Edit Mode: the UV map read 0 corners of 60); ``to_mesh()`` reads it whole."""


def _corner_layer(values, count: int, what: str, name: str):
    if len(values) != count:
        raise IncompleteMesh(f"{name}: {what} has {len(values)} of {count} corners")
    return values


def mesh_from_blender(me, name: str, source: dict | None = None) -> TriMesh | None:
    """A welded :class:`TriMesh` of a Blender Mesh datablock (evaluated: modifiers applied), None if empty.

    Per corner it keeps Blender's shading normals (``corner_normals``) and the active UV map,
    per triangle the material index: what Blender itself shades with.  Raises :class:`IncompleteMesh`
    when a corner layer does not cover every corner."""
    nt = len(me.loop_triangles)
    if nt == 0:
        return None
    nv, nl = len(me.vertices), len(me.loops)
    co = np.empty(nv * 3, dtype=np.float32)
    me.vertices.foreach_get("co", co)
    tri = np.empty(nt * 3, dtype=np.int32)
    me.loop_triangles.foreach_get("vertices", tri)
    loops = np.empty(nt * 3, dtype=np.int32)
    me.loop_triangles.foreach_get("loops", loops)
    mat = np.empty(nt, dtype=np.int32)
    me.loop_triangles.foreach_get("material_index", mat)
    normals = None
    if hasattr(me, "corner_normals") and nl:  # Blender 4.1+: flat, smooth, sharp edges, custom normals
        cn = np.empty(nl * 3, dtype=np.float32)
        _corner_layer(me.corner_normals, nl, "corner_normals", name).foreach_get("vector", cn)
        normals = cn.reshape(-1, 3)[loops].reshape(nt, 3, 3)
    uvs = None
    layer = me.uv_layers.active
    if layer is not None and nl:
        uv = np.empty(nl * 2, dtype=np.float32)
        _corner_layer(layer.uv, nl, f"UV map {layer.name!r}", name).foreach_get("vector", uv)
        uvs = uv.reshape(-1, 2)[loops].reshape(nt, 3, 2)
    colors = _corner_colors(me, tri.reshape(-1, 3), loops.reshape(-1, 3))
    positions, triangles = weld(co.reshape(-1, 3).astype(np.float64), tri.reshape(-1, 3))
    return TriMesh(
        positions,
        triangles,
        name=name,
        source=source or {"type": "blender", "object": name},
        normals=normals,
        uvs=uvs,
        material_index=mat if mat.any() else None,
        corner_colors=colors,
    )


def _corner_colors(me, tri: np.ndarray, loops: np.ndarray) -> np.ndarray | None:
    """The mesh's render colour attribute (the one a Color Attribute node with no name reads) as linear
    RGB per triangle corner (T, 3, 3), from the point or the corner domain; None without one."""
    attrs = getattr(me, "color_attributes", None)
    if attrs is None or len(attrs) == 0:
        return None
    name = getattr(attrs, "default_color_name", "") or attrs.active_color_name
    attr = attrs.get(name) if name else None
    if attr is None or attr.domain not in ("POINT", "CORNER"):
        return None
    _corner_layer(attr.data, len(me.vertices) if attr.domain == "POINT" else len(me.loops), f"colour {name!r}", me.name)
    values = np.empty(len(attr.data) * 4, np.float32)
    attr.data.foreach_get("color", values)  # linear for byte and float colours alike
    rgb = values.reshape(-1, 4)[:, :3]
    return rgb[tri if attr.domain == "POINT" else loops]


def from_blender_object(obj, depsgraph) -> TriMesh | None:
    """Welded mesh of a Blender object as evaluated (modifiers applied), in object space (None: no geometry)."""
    evaluated = obj if obj.is_evaluated else obj.evaluated_get(depsgraph)
    try:
        me = evaluated.to_mesh()
    except RuntimeError:
        return None
    if me is None:
        return None
    try:
        return mesh_from_blender(me, obj.name, {"type": "blender", "object": obj.name})
    finally:
        evaluated.to_mesh_clear()


def read_mesh(obj, depsgraph=None, me=None) -> TriMesh | None:
    """The object's evaluated mesh (``me``: an instance's own evaluated Mesh); a checker-floor plane is
    marked as the floor (``is_floor``)."""
    original = obj.original
    if me is not None:
        try:
            mesh = mesh_from_blender(me, original.name, {"type": "blender", "object": original.name})
        except IncompleteMesh:  # read it whole through to_mesh()
            mesh = from_blender_object(obj, depsgraph)
    else:
        mesh = from_blender_object(obj, depsgraph)
    if mesh is not None and getattr(original, "shadow_toolkit_checker", 0.0) > 0.0:
        size = _is_floor_mesh(mesh)
        if size > 0.0:
            mesh.source.update(type="floor", size=size)
    return mesh


class SceneSync:
    """Meshes and materials read from Blender, kept until the depsgraph says they changed.

    The overlay redraws on every mouse move; reading, welding and hashing an unchanged
    mesh each time would dominate the frame.  ``mark`` (from a ``depsgraph_update_post``
    handler) flags objects whose geometry changed; :meth:`mesh` re-reads only those.  Meshes
    are keyed by (object, mesh datablock) name, so every instance of one mesh finds the same
    entry, and a mesh kept here keeps its ``TriMesh`` identity, so its content key and every
    GPU batch built from it stay cached too.  ``stats['mesh_reads']`` counts reads.
    """

    def __init__(self):
        self._meshes: dict[tuple, TriMesh | None] = {}
        self._materials: dict[str, tuple] = {}
        self._images: dict[tuple, Image] = {}
        self._dirty: set[str] = set()
        self._all_dirty = False
        self.stats: Counter = Counter()

    def mark(self, names) -> None:
        self._dirty.update(names)

    def mark_all(self) -> None:
        self._all_dirty = True

    def mark_materials(self) -> None:
        """A material, node tree or image changed: read materials again on the next frame."""
        self._materials.clear()
        self._images.clear()

    def clear(self) -> None:
        self._meshes.clear()
        self._materials.clear()
        self._images.clear()
        self._dirty.clear()
        self._all_dirty = False

    def _settle(self) -> None:
        if self._all_dirty:
            self.clear()
        elif self._dirty:
            for key in [k for k in self._meshes if k[0] in self._dirty]:
                del self._meshes[key]
            self._dirty.clear()

    def key(self, obj, me=None) -> tuple:
        """The cache key of an instance's mesh (``me``: its evaluated Mesh; None: read through the object)."""
        return obj.original.name, me.name if me is not None else ""

    def mesh(self, obj, depsgraph=None, me=None, key=None) -> TriMesh | None:
        """The instance's mesh, read unless kept (``key``: :meth:`key` of ``obj, me``, when the caller has it)."""
        self._settle()
        key = self.key(obj, me) if key is None else key
        if key not in self._meshes:
            self._meshes[key] = read_mesh(obj, depsgraph, me)
            self.stats["mesh_reads"] += 1
        return self._meshes[key]

    def material(self, mat) -> tuple[Material, list[str]]:
        got = self._materials.get(mat.name)
        if got is None:
            got = self._materials[mat.name] = material_from_blender(mat, self._images)
            self.stats["material_reads"] += 1
        return got

    def prune(self, keep: set) -> None:
        """Forget meshes not seen in the last scene (deleted, hidden, renamed)."""
        for key in list(self._meshes):
            if key not in keep:
                del self._meshes[key]

    def __len__(self):
        return len(self._meshes)


def _uses(obj) -> bool:
    """The light's "take part" switch, read on the original (the user's data, current even before re-evaluation)."""
    return bool(getattr(obj.original, "shadow_toolkit_use", True))


def _evaluated(obj, depsgraph):
    return obj if obj.is_evaluated else obj.evaluated_get(depsgraph)


class SceneTooLarge(ValueError):
    """The scene has more triangles than the caller's limit (checked before any mesh is read)."""


def _mesh_triangles(me) -> int:
    """Triangles of an evaluated mesh without triangulating: loops - 2 * polygons."""
    return len(me.loops) - 2 * len(me.polygons)


def render_size(bl_scene) -> tuple[int, int]:
    """The size Blender renders the scene at: resolution x percentage, rounded down as Blender does."""
    r = bl_scene.render
    return max(1, r.resolution_x * r.resolution_percentage // 100), max(
        1, r.resolution_y * r.resolution_percentage // 100
    )


def _holdout_collections(view_layer) -> set[str]:
    """Names of the collections set to Holdout in the view layer (children inherit it)."""
    out: set[str] = set()

    def walk(lc, inherited: bool) -> None:
        held = inherited or bool(getattr(lc, "holdout", False))
        if held:
            out.add(lc.collection.name)
        for child in lc.children:
            walk(child, held)

    if view_layer is not None:
        walk(view_layer.layer_collection, False)
    return out


def _is_holdout(orig, held: set[str]) -> bool:
    if getattr(orig, "is_holdout", False):
        return True
    return bool(held) and any(c.name in held for c in orig.users_collection)


def holdout_test(depsgraph, render: bool):
    """``test(original object, instancer or None) -> bool``: whether an instance is a holdout in a
    render (the object's Holdout, or a holdout collection of the view layer); never outside renders."""
    if not render:
        return lambda orig, parent: False
    held = _holdout_collections(getattr(depsgraph, "view_layer", None))
    return lambda orig, parent: _is_holdout(orig, held) or (parent is not None and _is_holdout(parent, held))


def _instances(depsgraph, names, visible, render: bool, matrices: bool = True):
    """``(evaluated object, world matrix, instancer original or None)`` of every mesh and light shown
    (``matrices=False``: None for the matrix, for a pass that only counts).

    The objects an instance yields are only valid until the iteration moves on (Blender reuses
    them): whatever is read from one must be read before taking the next."""
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type not in ("MESH", "LIGHT"):
            continue
        orig = obj.original
        parent = inst.parent.original if inst.is_instance and inst.parent is not None else None
        if names is not None and orig.name not in names and (parent is None or parent.name not in names):
            continue
        if render:
            if orig.hide_render or (parent is not None and parent.hide_render):
                continue
        if visible is not None and not visible(parent if parent is not None else orig):
            continue
        yield obj, matrix_np(inst.matrix_world) if matrices else None, parent


def _in_edit_mode(obj, me) -> bool:
    """Whether ``obj`` is in Edit Mode: it then evaluates to Blender's edit-mesh wrapper, which shows no
    polygons (found by the real-window tests: the edited object's shadow vanished while editing)."""
    return me is not None and len(me.polygons) == 0 and getattr(obj.original, "mode", "") == "EDIT"


def _read_instance_mesh(obj, me, depsgraph, cache, editing: bool, key=None) -> TriMesh | None:
    """An instance's mesh: its own evaluated Mesh, or, in Edit Mode, the edit mesh through ``to_mesh()``."""
    if editing:
        return cache.mesh(obj, depsgraph, key=key) if cache is not None else read_mesh(obj, depsgraph)
    return cache.mesh(obj, me=me, key=key) if cache is not None else read_mesh(obj, me=me)


def _object_materials(obj, me, cache, warnings: list) -> list:
    """The materials of a mesh instance, by slot (object-linked slots override the mesh's)."""
    mats = list(me.materials)
    slots = obj.material_slots
    if len(slots) == len(mats):
        mats = [s.material if s.link == "OBJECT" else m for s, m in zip(slots, mats)]
    out = []
    for m in mats:
        if m is None:
            out.append(None)
            continue
        m = m.original
        got = cache.material(m) if cache is not None else material_from_blender(m)
        out.append(got[0])
        for w in got[1]:
            if w not in warnings:
                warnings.append(w)
    return out


def _object_color(orig) -> np.ndarray:
    color = tuple(orig.color[:3])
    return np.array(color if color != (1.0, 1.0, 1.0) else DEFAULT_COLOR, dtype=np.float64)


def scene_from_blender(
    bl_scene,
    depsgraph,
    width: int | None = None,
    height: int | None = None,
    objects=None,
    cache=None,
    max_triangles: int | None = None,
    visible=None,
    render: bool = False,
    origins: list | None = None,
) -> Scene:
    """A core Scene of what ``bl_scene`` shows: mesh instances, lights, the active camera and the world.

    Everything is read from the depsgraph's evaluated instances (modifiers, animation and
    drivers applied: a render depsgraph of frame 2 gives frame 2's placement).
    ``objects`` restricts it to those objects (and what they instance); ``cache`` (a
    :class:`SceneSync`) reuses meshes and materials that did not change; ``visible(original
    object) -> bool`` leaves out what a viewport hides; ``render`` leaves out ``hide_render``
    objects and holdouts.  Lights whose ``shadow_toolkit_use`` is off are left out.  With
    ``max_triangles`` (0: automatic, what fits in GPU memory: :mod:`shadow_addon.core.budget`), a
    scene above it (instances counted) raises :class:`SceneTooLarge` before any mesh is read.  The
    placement frame (center, radius) is the bounding box of the meshes, for the techniques' defaults.
    ``origins`` (a list) gets per object ``(original name, from an instancer)`` (:mod:`.incremental`).
    """
    if not (width and height):
        width, height = render_size(bl_scene)
    names = {o.name for o in objects} if objects is not None else None
    if max_triangles is not None:  # a first pass counts, so nothing is read above the limit
        _check_triangle_limit(depsgraph, names, visible, render, max_triangles)
    scene_objects_, lights, seen, warnings = [], [], set(), []
    is_holdout = holdout_test(depsgraph, render)
    by_pointer: dict[int, TriMesh | None] = {}
    materials_by_pointer: dict[tuple, list] = {}
    for obj, matrix, parent in _instances(depsgraph, names, visible, render):
        if obj.type == "LIGHT":
            if _uses(obj):
                light = light_from_blender(obj, matrix)
                if light is not None:
                    lights.append(light)
            continue
        me = obj.data
        editing = _in_edit_mode(obj, me)
        if me is None or (len(me.polygons) == 0 and not editing):  # e.g. geometry nodes that output instances
            continue
        ptr = me.as_pointer()
        key = None
        if cache is not None:
            key = cache.key(obj, None if editing else me)
            seen.add(key)
        if ptr not in by_pointer:  # instances and linked duplicates share one evaluated mesh: read it once
            by_pointer[ptr] = _read_instance_mesh(obj, me, depsgraph, cache, editing, key)
        mesh = by_pointer[ptr]
        if mesh is None:
            continue
        orig = obj.original
        checker = float(getattr(orig, "shadow_toolkit_checker", 0.0))
        mats = []
        if checker <= 0.0 and len(me.materials):
            mkey = (ptr, orig.name)
            if mkey not in materials_by_pointer:
                materials_by_pointer[mkey] = _object_materials(obj, me, cache, warnings)
            mats = materials_by_pointer[mkey]
        kw = {"checker": checker, "materials": mats, "name": orig.name, "holdout": is_holdout(orig, parent)}
        scene_objects_.append(SceneObject(mesh, matrix, color=_object_color(orig), **kw))
        if origins is not None:
            origins.append((orig.name, parent is not None))
    if cache is not None and objects is None:
        cache.prune(seen)
    camera = None
    if bl_scene.camera is not None:
        camera = camera_from_blender(_evaluated(bl_scene.camera, depsgraph), depsgraph, width, height)
    scene = Scene(objects=scene_objects_, lights=lights, camera=camera, warnings=warnings)
    _world_and_frame(scene, bl_scene)
    return scene


def _check_triangle_limit(depsgraph, names, visible, render: bool, max_triangles: int) -> None:
    """:class:`SceneTooLarge` when the meshes to read hold more than ``max_triangles`` (0: what fits in GPU
    memory, :mod:`shadow_addon.core.budget`), before any mesh is read.  The limit is about memory: each distinct
    mesh counts once however many instances draw it (the renderer draws them instanced from one copy)."""
    per_mesh: dict[int, int] = {}
    instances = 0
    for obj, _m, _p in _instances(depsgraph, names, visible, render, matrices=False):
        if obj.type == "MESH" and obj.data is not None:
            ptr = obj.data.as_pointer()
            if ptr not in per_mesh:
                per_mesh[ptr] = _mesh_triangles(obj.data)
            instances += 1
    total = sum(per_mesh.values())
    if max_triangles <= 0:  # automatic: what fits in GPU memory
        refusal = budget.too_large(total, instances)
        if refusal:
            raise SceneTooLarge(refusal)
    elif total > max_triangles:
        raise SceneTooLarge(
            f"{total:,} triangles ({instances:,} mesh instances) is above the triangle limit ({max_triangles:,})"
        )


def _world_and_frame(scene: Scene, bl_scene) -> None:
    """The world's ambient (and background), and the placement frame: the meshes' bounding box, not the floor's
    (as the command line's scenes are framed)."""
    world, world_warnings = world_from_blender(bl_scene)
    scene.warnings.extend(world_warnings)
    scene.ambient = world if world is not None else np.zeros(3)
    scene.background = scene.ambient.copy()
    frame_scene(scene)


def frame_scene(scene: Scene) -> None:
    """The placement frame (center, radius): the meshes' bounding box (the floor's alone when there is nothing else)."""
    if scene.objects:
        set_frame(scene, *scene.world_bounds(include_floor=all(o.is_floor for o in scene.objects)))


def set_frame(scene: Scene, lo: np.ndarray, hi: np.ndarray) -> None:
    """The placement frame of the bounds ``lo`` - ``hi``: their centre and half-diagonal."""
    scene.center = (lo + hi) / 2.0
    scene.radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-6)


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
