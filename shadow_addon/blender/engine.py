"""Render engine entry: F12, ``render.render(animation=True)``, ``blender -b -E SHADOW_TOOLKIT -a``
and the 3D view's Rendered shading.

Blender calls :meth:`SHADOWTK_RenderEngine.render` once per frame with the frame's
evaluated depsgraph and, because ``bl_use_gpu_context`` is set, a GPU context current (in
background mode too).  The frame is rendered with the scene's technique and settings at
the scene's resolution and written into the ``Combined`` pass as scene-linear RGBA, so
Blender's colour management and file output apply as for any engine.

Rendered shading: :meth:`view_update` and :meth:`view_draw` (as Blender's Python render
engine template has them) hand over to the overlay's tested code: ``view_update`` notes the
depsgraph's updates exactly as the app handler does (:func:`.overlay.note_updates`: stale
frames, changed meshes), ``view_draw`` is :func:`.overlay.draw_view` in ``ENGINE`` mode for the
region's own view, with the overlay's caches (one renderer per region, idle redraws are a
blit, reduced frames while navigating).  Blender colour-manages the scene-linear frame and
draws its overlays on top, as for any engine.

With Film > Transparent the background is alpha 0 (premultiplied: RGB 0 too), else alpha is 1.

An animation keeps one renderer and its mesh cache (:data:`.state.RENDER_JOB`) from frame to
frame: an unchanged mesh is neither read again nor uploaded again.  A still frees them at
its end; an animation when the job ends (``render_complete`` / ``render_cancel``, see
:mod:`.lifetime`).
"""

from __future__ import annotations

import bpy
import numpy as np

from . import overlay, request, state


def combined_pixels(color: np.ndarray, transparent: bool) -> np.ndarray:
    """The renderer's ``(H, W, 4)`` colour (row 0 at the top, alpha 1 on surfaces, 0 off them) as
    the Combined pass's ``(H * W, 4)`` rows (row 0 at the bottom): premultiplied alpha with
    ``transparent`` (Film > Transparent), else opaque."""
    rgba = np.nan_to_num(color[::-1]).reshape(-1, 4)  # render results store row 0 at the bottom
    if transparent:
        rgba[:, 3] = np.clip(rgba[:, 3], 0.0, 1.0)
        rgba[:, :3] *= rgba[:, 3:4]
    else:
        rgba[:, 3] = 1.0
    return rgba


class SHADOWTK_RenderEngine(bpy.types.RenderEngine):
    bl_idname = "SHADOW_TOOLKIT"
    bl_label = "Shadow Toolkit"
    bl_use_gpu_context = True
    bl_use_preview = False
    bl_use_postprocess = True

    def render(self, depsgraph):
        bl_scene = depsgraph.scene
        width, height = request.render_size(bl_scene)
        result = self.begin_result(0, 0, width, height)
        try:
            self._render(depsgraph, bl_scene, width, height, result)
        finally:
            self.end_result(result)
            if not self.is_animation:  # a still's job ends here, while its GPU context is current
                state.RENDER_JOB.free()

    # -- Rendered shading in the 3D view ---------------------------------------------------------
    def view_update(self, context, depsgraph):
        """The scene or the view changed: note it like the depsgraph app handler (cheap, no GPU work)."""
        overlay.note_updates(depsgraph.scene, depsgraph)

    def view_draw(self, context, depsgraph):
        """Draw the toolkit's frame for this region's view (see :func:`.overlay.view_draw`)."""
        overlay.view_draw(context, depsgraph)

    def _render(self, depsgraph, bl_scene, width, height, result) -> None:
        self.update_stats("Shadow Toolkit", "Syncing scene")
        try:
            renderer, cache = state.RENDER_JOB.frame(f"{bl_scene.name}/{depsgraph.view_layer.name}")
            req = request.build(bl_scene, depsgraph, size=(width, height), cache=cache)
            self.update_progress(0.2)
            self.update_stats("Shadow Toolkit", f"Rendering {bl_scene.shadow_toolkit.technique} at {width}x{height}")
            frame = req.render(renderer)
        except Exception as exc:  # noqa: BLE001 - reported in the render window / console, no traceback
            self.report({"ERROR"}, request.first_line(exc))
            return
        self.update_progress(0.9)
        result.layers[0].passes["Combined"].rect = combined_pixels(frame.color, bl_scene.render.film_transparent)
        for w in frame.warnings:  # once per render job: an animation does not repeat them every frame
            if w not in state.RENDER_JOB.reported:
                state.RENDER_JOB.reported.add(w)
                self.report({"WARNING"}, w)
        self.update_stats("Shadow Toolkit", f"{frame.technique}: {frame.timings.get('total', 0.0):.0f} ms")
        self.update_progress(1.0)


classes = (SHADOWTK_RenderEngine,)


def _compat_panels():
    """Blender's own panels that make sense for this engine (dimensions and output are engine-agnostic)."""
    return [
        getattr(bpy.types, name)
        for name in ("RENDER_PT_color_management", "DATA_PT_lens", "DATA_PT_camera", "DATA_PT_light")
        if hasattr(bpy.types, name)
    ]


def register() -> None:
    for panel in _compat_panels():
        if hasattr(panel, "COMPAT_ENGINES"):
            panel.COMPAT_ENGINES.add(SHADOWTK_RenderEngine.bl_idname)


def unregister() -> None:
    for panel in _compat_panels():
        if hasattr(panel, "COMPAT_ENGINES"):
            panel.COMPAT_ENGINES.discard(SHADOWTK_RenderEngine.bl_idname)
