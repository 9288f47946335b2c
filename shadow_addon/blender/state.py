"""What the add-on's modules share, owned by one leaf module that imports no other add-on module.

- :data:`SPECS`: technique -> setting key -> how its property is stored (filled when the
  property groups are generated, read by the panels and :func:`properties.technique_settings`);
- :data:`REPORTS`: the manifold reports shown in the panel (marked by the depsgraph handler);
- :data:`STATE`: the overlay's caches (scene sync, renderers per region, last error);
- :data:`RENDER_JOB`: the render engine's renderer and mesh caches for the render job in
  progress (one F12 or one animation), freed when the job ends;
- :func:`tag_redraw`: redraw every 3D view; :func:`settings_changed` also tells the idle
  blit that what it drew is stale.

Before this module existed, ``overlay`` and ``properties`` imported each other to reach these.
"""

from __future__ import annotations

import zlib
from collections import Counter
from dataclasses import dataclass

import bpy
import numpy as np

from ..bridge import sync

MAX_RENDERERS = 8
"""Renderers kept for regions; the least recently drawn ones are freed beyond this."""

SPECS: dict[str, dict[str, dict]] = {}
"""technique name -> setting key -> spec (``prop`` name, ``kind``, ``use`` toggle name or None, ``label``)."""

REPORTS = sync.ReportCache()
"""The add-on's one report cache (marked by the overlay's depsgraph handler)."""


@dataclass
class ViewEntry:
    """What a region last drew: the key of its render, the renderer that holds it, at what scale."""

    render_key: tuple  # size, view matrices, technique settings, scene generation: equal -> nothing to render
    renderer_key: object  # the key of :meth:`OverlayState.renderer` whose textures hold the frame
    view_key: tuple  # view matrices and region size: a change is navigation
    scale: float = 1.0  # < 1: a reduced frame drawn while the view moved, refined when it stops


class OverlayState:
    """Everything the overlay (and the engine's Rendered shading) caches between redraws."""

    def __init__(self):
        self.sync = sync.SceneSync()
        self.resources = None  # shared Resources, made with the first renderer
        self.renderers: dict[object, object] = {}  # region key -> Renderer (insertion order = LRU)
        self.views: dict[object, ViewEntry] = {}  # region key -> what it drew last
        self.generation = 0  # bumped by every depsgraph update, undo, file load and toolkit setting change
        self.scene_signature: tuple | None = None  # visible objects and world at the last render
        self.stats: Counter = Counter()  # renders, blits (idle redraws), navigate_renders, refines
        self.last_move = 0.0  # time.monotonic() of the last reduced frame (the refine timer waits for calm)
        self.error: str | None = None  # last problem, shown in the panel instead of a traceback
        self.frames = 0
        self.last_info: dict = {}

    def renderer(self, key: int):
        from ..render.renderer import Renderer

        r = self.renderers.pop(key, None)
        if r is None:
            r = Renderer()
            if self.resources is None:
                self.resources = r.resources
            else:
                r.resources = self.resources  # batches shared by every view of the scene
            while len(self.renderers) >= MAX_RENDERERS:
                old_key = next(iter(self.renderers))
                self._free_renderer(self.renderers.pop(old_key))
                for view_key in [k for k, e in self.views.items() if e.renderer_key == old_key]:
                    del self.views[view_key]
        self.renderers[key] = r
        return r

    def _free_renderer(self, r) -> None:
        shared = r.resources
        r.resources = type(shared)()  # free the renderer's own targets, not the shared batches
        r.free()
        r.resources = shared

    def free(self) -> None:
        for r in self.renderers.values():
            self._free_renderer(r)
        self.renderers.clear()
        self.views.clear()
        if self.resources is not None:
            self.resources.free()
        self.resources = None
        self.sync.clear()
        self.error = None


STATE = OverlayState()
"""The overlay's caches (one per Blender session)."""


def settings_changed() -> None:
    """A toolkit setting changed: what every view drew is stale (the idle blit re-renders); redraw."""
    STATE.generation += 1
    tag_redraw()


def add_app_handlers(pairs) -> None:
    """Append each ``(handler list name, function)`` to ``bpy.app.handlers`` once (idempotent)."""
    for name, fn in pairs:
        handlers = getattr(bpy.app.handlers, name)
        if fn not in handlers:
            handlers.append(fn)


def remove_app_handlers(pairs) -> None:
    """Remove every occurrence of each ``(handler list name, function)`` from ``bpy.app.handlers``."""
    for name, fn in pairs:
        handlers = getattr(bpy.app.handlers, name)
        while fn in handlers:
            handlers.remove(fn)


def tag_redraw() -> None:
    """Redraw every 3D view (settings changed)."""
    wm = getattr(bpy.context, "window_manager", None)
    if wm is None:
        return
    for window in wm.windows:
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


# -- the render engine's job ---------------------------------------------------------------------------


def _read_attribute(me, name: str, field: str, fallback, prop: str, dtype, count: int) -> np.ndarray:
    """An attribute as a flat numpy array (the generic attribute API; ``fallback`` where it is missing)."""
    out = np.empty(count, dtype)
    attr = me.attributes.get(name)
    if attr is not None:
        attr.data.foreach_get(field, out)
    else:
        fallback.foreach_get(prop, out)
    return out


def geometry_fingerprint(obj) -> tuple | None:
    """A cheap summary of an evaluated mesh object's geometry: equal summaries, equal welded mesh.

    Vertex positions, corner vertex indices and polygon starts (modifiers, shape keys and
    armatures applied, as the depsgraph evaluated them) hashed with CRC-32, their counts, and
    whether the object is marked as a checker floor; with them what else
    :func:`~shadow_addon.bridge.sync.mesh_from_blender` reads: material indices, the shading
    flags and custom normals that make corner normals, and the active UV map (a mesh reader that
    grows must add what it reads here).
    """
    me = obj if me_given(obj) else obj.data
    if me is None:
        return None
    nv, nl = len(me.vertices), len(me.loops)
    co = _read_attribute(me, "position", "vector", me.vertices, "co", np.float32, nv * 3)
    cv = _read_attribute(me, ".corner_vert", "value", me.loops, "vertex_index", np.int32, nl)
    starts = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("loop_start", starts)
    checker = float(getattr(getattr(obj, "original", None), "shadow_toolkit_checker", 0.0)) > 0.0
    extra = []
    for attr in me.attributes:
        if attr.name in _SHADING_ATTRIBUTES or (me.uv_layers.active and attr.name == me.uv_layers.active.name):
            extra.append((attr.name, _attribute_crc(attr)))
    return nv, nl, len(starts), zlib.crc32(co), zlib.crc32(cv), zlib.crc32(starts), checker, tuple(extra)


_SHADING_ATTRIBUTES = ("material_index", "sharp_face", "sharp_edge", "custom_normal")
"""Mesh attributes besides positions and corners that change what the G-buffer draws."""


def me_given(obj) -> bool:
    """Whether ``obj`` is a Mesh datablock itself (an instance's evaluated mesh) rather than an object."""
    return isinstance(obj, bpy.types.Mesh)


def _attribute_crc(attr) -> int:
    """CRC-32 of an attribute's values (any type, through its ``value`` / ``vector`` field)."""
    n = len(attr.data)
    width = {"FLOAT2": 2, "FLOAT_VECTOR": 3, "INT16_2D": 2, "INT32_2D": 2}.get(attr.data_type, 1)
    field = "vector" if attr.data_type in ("FLOAT2", "FLOAT_VECTOR") else "value"
    dtype = {"BOOLEAN": bool, "INT": np.int32, "INT8": np.int8}.get(attr.data_type, np.float32)
    try:
        out = np.empty(n * width, dtype)
        attr.data.foreach_get(field, out)
    except (TypeError, RuntimeError, AttributeError):
        return -1  # an attribute type read differently: counts as changed each frame
    return zlib.crc32(out.tobytes())


class GeometrySync(sync.SceneSync):
    """A :class:`~shadow_addon.bridge.sync.SceneSync` for the frames of one render job.

    No depsgraph handler marks it between the frames of an animation, so each object's
    evaluated geometry is fingerprinted (:func:`geometry_fingerprint`) every frame and
    re-read only when the fingerprint changed: a moving object keeps its mesh (only its
    matrix changes), a deforming one is read again.
    """

    def __init__(self):
        super().__init__()
        self._prints: dict[str, tuple | None] = {}

    def mesh(self, obj, depsgraph=None, me=None):
        fp = geometry_fingerprint(me if me is not None else obj)
        if me is not None:
            fp = (fp, float(getattr(obj.original, "shadow_toolkit_checker", 0.0)) > 0.0)
        key = (obj.original.name, me.name if me is not None else "")
        if self._prints.get(key, ...) != fp:
            self._prints[key] = fp
            self._meshes.pop(key, None)  # this mesh changed: read it again
        return super().mesh(obj, depsgraph, me)

    def prune(self, keep: set) -> None:
        super().prune(keep)
        for key in list(self._prints):
            if key not in keep:
                del self._prints[key]

    def clear(self) -> None:
        super().clear()
        self._prints.clear()


class RenderJob:
    """One renderer and a mesh cache per scene and view layer, kept from frame to frame of one render job.

    The engine asks for them with :meth:`frame` every frame; the first frame makes the
    renderer.  :meth:`free` releases everything (the engine calls it after a still, the
    ``render_complete`` / ``render_cancel`` handlers after an animation) and keeps the
    job's counts in :attr:`last` (frames, renderers made, mesh reads, batches built, ...).
    """

    def __init__(self):
        self.renderer = None
        self.syncs: dict[str, GeometrySync] = {}
        self.stats: Counter = Counter()
        self.last: dict = {}
        self.reported: set[str] = set()  # warnings already reported in this job

    def frame(self, layer: str = ""):
        """``(renderer, mesh cache)`` for this frame of the job; ``layer`` names the scene and view layer."""
        if self.renderer is None:
            from ..render.renderer import Renderer

            self.renderer = Renderer()
            self.stats["renderers_made"] += 1
        cache = self.syncs.get(layer)
        if cache is None:
            cache = self.syncs[layer] = GeometrySync()
        self.stats["frames"] += 1
        return self.renderer, cache

    def free(self) -> None:
        if self.renderer is None and not self.syncs:
            return
        last = dict(self.stats)
        last["mesh_reads"] = sum(c.stats["mesh_reads"] for c in self.syncs.values())
        if self.renderer is not None:
            last.update(self.renderer.resources.stats)
            self.renderer.free()
        self.last = last
        self.renderer = None
        self.syncs.clear()
        self.stats = Counter()
        self.reported = set()

    def __len__(self) -> int:
        return int(self.renderer is not None)


RENDER_JOB = RenderJob()
"""The render engine's job in progress (empty between jobs)."""
