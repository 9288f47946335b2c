"""What the add-on's modules share, owned by one leaf module that imports no other add-on module.

- :data:`SPECS`: technique -> setting key -> how its property is stored (filled when the
  property groups are generated, read by the panels and :func:`properties.technique_settings`);
- :data:`REPORTS`: the manifold reports shown in the panel (marked by the depsgraph handler);
- :data:`STATE`: the overlay's caches (scene sync, renderers per region, last error);
- :func:`tag_redraw`: redraw every 3D view; :func:`settings_changed` also tells the idle
  blit that what it drew is stale.

Before this module existed, ``overlay`` and ``properties`` imported each other to reach these.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import bpy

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


def tag_redraw() -> None:
    """Redraw every 3D view (settings changed)."""
    wm = getattr(bpy.context, "window_manager", None)
    if wm is None:
        return
    for window in wm.windows:
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()
