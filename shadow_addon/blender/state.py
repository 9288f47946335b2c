"""What the add-on's modules share, owned by one leaf module that imports no other add-on module.

- :data:`SPECS`: technique -> setting key -> how its property is stored (filled when the
  property groups are generated, read by the panels and :func:`properties.technique_settings`);
- :data:`REPORTS`: the manifold reports shown in the panel (marked by the depsgraph handler);
- :data:`STATE`: the overlay's caches (scene sync, renderers per region, last error);
- :data:`RENDER_JOB`: the render engine's renderer and mesh caches, kept from render to render
  (F12 after F12, animation after animation) and freed on file load, disable and exit;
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
from ..bridge.incremental import KeptScene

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
    prepared: bool = False  # made by the PRE_VIEW handler of the redraw now being drawn (its POST_VIEW draws it)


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
    attributes = me.attributes
    uv = me.uv_layers.active
    extra = []
    for name in _SHADING_ATTRIBUTES + ((uv.name,) if uv is not None else ()):
        attr = attributes.get(name)  # a look-up each: cheaper than walking every attribute
        if attr is not None:
            extra.append((name, _attribute_crc(attr)))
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
    """The render engine's :class:`~shadow_addon.bridge.sync.SceneSync`, kept from render to render.

    Meshes are keyed by the original object's ``session_uid`` (unique in a Blender session, kept
    across renames and undo; two objects named alike in different libraries differ), the evaluated
    mesh's name and whether the object is a checker floor.  What changed between renders is told in
    two ways:

    - **trusted** (a still, or an animation's first frame, at the frame the last render saw): the
      ``depsgraph_update_post`` handler (:meth:`RenderJob.note_updates`) marked every object whose
      geometry changed since (an edited mesh marks its users, a modifier's moved target marks the
      modified object: Blender reports it as a geometry update).  Unmarked meshes are kept as they
      are, at no cost per object; a moved object costs a matrix.
    - **verified** (every other animation frame, after undo, and whenever the frame differs from
      the last render's): each object's evaluated geometry is fingerprinted
      (:func:`geometry_fingerprint`) and re-read only when the fingerprint changed.  A mesh with no
      fingerprint yet is re-read unless the frame is trusted.

    Objects in Edit Mode are read again every render (Blender's edit mesh is converted each time).
    ``stats['mesh_reads']`` and ``stats['fingerprints']`` count the work done.
    """

    def __init__(self):
        super().__init__()
        self._prints: dict[tuple, tuple | None] = {}
        self._dirty_uids: set[int] = set()
        self._verify_next = False  # undo: nothing the handler said before it holds
        self.last_frame: tuple | None = None  # (frame, subframe) of the last render
        self.trusted = False
        self.fingerprint = False
        self.kept = KeptScene()  # the last core scene, for F12 on a kept depsgraph (bridge/incremental.py)

    # -- what the handler says --------------------------------------------------------------------
    def mark_uids(self, uids) -> None:
        """These original objects' geometry changed: read them again on the next render."""
        self._dirty_uids.update(uids)

    def reread_materials(self) -> None:
        """Read materials again on the next frame, keeping the images' pixels (a new job: an edit the
        handler could not see, e.g. an animated colour, shows)."""
        self._materials.clear()

    def mark_all(self) -> None:
        """Undo or redo: verify every mesh by its fingerprint on the next render (unprinted: read again)."""
        self._verify_next = True
        self.kept.clear()

    # -- one frame -------------------------------------------------------------------------------
    def begin(self, frame: tuple, animation: bool) -> set[int]:
        """Start a frame: decide trusted or verified, and take the handler's marks made so far
        (marks that arrive while this frame renders stay for the next one)."""
        self.trusted = not self._verify_next and self.last_frame == frame
        self.fingerprint = animation or not self.trusted
        self._verify_next = False
        self.last_frame = frame
        dirty, self._dirty_uids = self._dirty_uids, set()
        for key in [k for k in self._meshes if k[0] in dirty]:
            del self._meshes[key]
            self._prints.pop(key, None)
        return dirty

    def key(self, obj, me=None) -> tuple:
        original = obj.original
        checker = float(getattr(original, "shadow_toolkit_checker", 0.0)) > 0.0
        return original.session_uid, me.name if me is not None else "", checker

    def mesh(self, obj, depsgraph=None, me=None, key=None):
        key = self.key(obj, me) if key is None else key
        if me is None and getattr(obj.original, "mode", "") == "EDIT":
            self._meshes.pop(key, None)  # Edit Mode: Blender's edit mesh is read afresh
            self._prints.pop(key, None)
        elif self.fingerprint:
            fp = geometry_fingerprint(me if me is not None else obj)
            self.stats["fingerprints"] += 1
            old = self._prints.get(key, ...)
            if (old is ... and not self.trusted) or (old is not ... and old != fp):
                self._meshes.pop(key, None)  # changed, or unknown and not vouched for: read again
            self._prints[key] = fp
        if key not in self._meshes:
            self._meshes[key] = read_mesh_counted(self, obj, depsgraph, me)
            if not self.fingerprint:
                self._prints.pop(key, None)  # a print of an older version would wrongly vouch for it
        return self._meshes[key]

    def prune(self, keep: set) -> None:
        super().prune(keep)
        for key in list(self._prints):
            if key not in keep:
                del self._prints[key]

    def clear(self) -> None:
        super().clear()
        self._prints.clear()
        self._dirty_uids.clear()
        self.last_frame = None
        self.kept.clear()


def read_mesh_counted(cache, obj, depsgraph, me):
    """:func:`~shadow_addon.bridge.sync.read_mesh`, counted in ``cache.stats['mesh_reads']``."""
    cache.stats["mesh_reads"] += 1
    return sync.read_mesh(obj, depsgraph, me)


MAX_LAYERS = 4
"""Scene / view layer mesh caches the render engine keeps; the least recently rendered go first."""


class RenderJob:
    """The render engine's renderer and per scene / view layer mesh caches, kept from render to render.

    F12 after F12, animation after animation: the renderer keeps its GPU batches, per-mesh
    technique data and (where the GPU context allows) targets and shadow maps; the caches keep
    every mesh and material read from Blender.  Freed (:meth:`free`) only when a file is loaded,
    the add-on is disabled or the process exits (:mod:`.lifetime`).

    A render job is one F12 or one animation: :meth:`begin_job` (``render_init``) and
    :meth:`end_job` (``render_complete`` / ``render_cancel``) delimit it; :attr:`last` holds the
    counts of the last job (frames, renderers made, mesh reads, fingerprints, batches built, ...,
    each the job's own) and :attr:`reported` the warnings already reported in the job in progress.

    In a window Blender gives each render job its own GPU context and frees it when the job is
    done (``RE_FreeUnusedGPUResources``, from the event loop); framebuffers and vertex arrays
    belong to one context, so there :meth:`release_context` frees the renderer's targets and
    techniques (their framebuffers) at the end of each frame, while it is current; batches,
    textures and every CPU cache stay (buffers and textures are shared between contexts, and
    Blender remakes a batch's vertex array in a new context).  In background mode the context
    lives as long as the process: everything stays.
    """

    def __init__(self):
        self.renderer = None
        self.syncs: dict[str, GeometrySync] = {}
        self.stats: Counter = Counter()
        self.last: dict = {}
        self.reported: set[str] = set()  # warnings already reported in this job
        self.in_job = False
        self._base: Counter = Counter()  # the renderer's resources stats when the job began
        self._material_update = False  # the handler saw an update of something besides objects and meshes

    # -- the handler ----------------------------------------------------------------------------
    def note_updates(self, depsgraph) -> None:
        """``depsgraph_update_post``: mark the objects whose geometry changed in every cache; an
        update of anything but objects and meshes (materials, node trees, images, the world, the
        scene, or an update Blender reports with no IDs, as it does for a material colour) makes
        materials be read again."""
        if not self.syncs:
            return
        updates = list(depsgraph.updates)
        uids, meshes = set(), set()
        if not updates:
            self._material_update = True
        for update in updates:
            ident = update.id
            if isinstance(ident, bpy.types.Object):
                if update.is_updated_geometry:
                    uids.add(ident.original.session_uid)
            elif isinstance(ident, bpy.types.Mesh):
                if update.is_updated_geometry:  # a material edit updates its meshes too, geometry unchanged
                    meshes.add(ident.original.session_uid)
            else:  # objects moved or edited leave materials as read
                self._material_update = True
        if meshes:  # a Mesh datablock edit: every object using it
            for ob in bpy.data.objects:
                data = ob.data
                if ob.type == "MESH" and data is not None and data.session_uid in meshes:
                    uids.add(ob.session_uid)
        if uids:
            for cache in self.syncs.values():
                cache.mark_uids(uids)

    def note_undo(self) -> None:
        """Undo / redo: verify every mesh on the next render, and read materials again."""
        for cache in self.syncs.values():
            cache.mark_all()
        self._material_update = True

    def note_engine(self, kept: bool) -> None:
        """A frame starts on an engine Blender kept from an earlier render (Persistent Data) or on a new one:
        counted as ``engines_kept`` / ``engines_new`` in the job's counts."""
        self.stats["engines_kept" if kept else "engines_new"] += 1

    # -- jobs -----------------------------------------------------------------------------------
    def begin_job(self) -> None:
        """A render job starts: its counts and its reported warnings start empty."""
        self.in_job = True
        self.stats = Counter()
        self.reported = set()
        for cache in self.syncs.values():
            cache.stats = Counter()
            cache.kept.stats = Counter()
        self._base = Counter(self.renderer.resources.stats) if self.renderer is not None else Counter()

    def end_job(self) -> None:
        """A render job ended: keep its counts in :attr:`last` (nothing is freed)."""
        if not self.in_job:
            return
        self.in_job = False
        last = dict(self.stats)
        for name in ("mesh_reads", "fingerprints", "material_reads"):
            last[name] = sum(c.stats[name] for c in self.syncs.values())
        for name in ("scenes_kept", "scenes_patched", "scenes_read"):
            last[name] = sum(c.kept.stats[name] for c in self.syncs.values())
        if self.renderer is not None:
            stats = self.renderer.resources.stats
            last.update({k: v - self._base.get(k, 0) for k, v in stats.items()})
        self.last = last

    def frame(self, layer: str = "", frame: tuple = (0, 0.0), animation: bool = False):
        """``(renderer, mesh cache)`` for this frame; ``layer`` names the scene and view layer, ``frame``
        is the depsgraph's ``(frame, subframe)``."""
        if not self.in_job:  # no render_init seen (e.g. the handlers were not registered)
            self.begin_job()
        if self.renderer is None:
            from ..render.renderer import Renderer

            self.renderer = Renderer()
            self.stats["renderers_made"] += 1
        cache = self.syncs.pop(layer, None)
        if cache is None:
            cache = GeometrySync()
        self.syncs[layer] = cache  # most recently rendered last
        while len(self.syncs) > MAX_LAYERS:
            self.syncs.pop(next(iter(self.syncs))).clear()
        if self._material_update:  # a material, node tree, image or world edit: materials and images again
            cache.mark_materials()
        elif self.stats["frames"] == 0:  # materials once per job besides (cheap: one read per material)
            cache.reread_materials()
        self._material_update = False
        cache.begin(frame, animation)
        self.stats["frames"] += 1
        if cache.trusted and not cache.fingerprint:
            self.stats["trusted_frames"] += 1
        return self.renderer, cache

    def release_context(self) -> None:
        """Free what belongs to the current GPU context (the renderer's targets and techniques: their
        framebuffers), keep the batches, textures and CPU caches; call it while that context is current."""
        if self.renderer is None:
            return
        shared = self.renderer.resources
        self.renderer.resources = type(shared)()
        try:
            self.renderer.free()
        finally:
            self.renderer.resources = shared
        from ..core import gpu_util

        gpu_util.free_cache("transparent.framebuffers")  # keyed by texture ids: a new target could match an old one

    def free(self) -> None:
        """Free everything (file load, add-on disabled, exit); a job in progress keeps its counts."""
        if self.in_job:
            self.end_job()
        if self.renderer is not None:
            self.renderer.free()
        self.renderer = None
        for cache in self.syncs.values():
            cache.clear()
        self.syncs.clear()

    def __len__(self) -> int:
        return int(self.renderer is not None)


RENDER_JOB = RenderJob()
"""The render engine's renderer and mesh caches (kept between renders, see :class:`RenderJob`)."""
