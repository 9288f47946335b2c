"""Render engine entry: F12, ``render.render(animation=True)``, ``blender -b -E SHADOW_TOOLKIT -a``
and the 3D view's Rendered shading.

Blender calls :meth:`SHADOWTK_RenderEngine.render` once per frame with the frame's
evaluated depsgraph and a GPU context current: in a window the render job's own (F12 runs in a
job thread, so ``bl_use_gpu_context`` is set there); in background mode (``blender -b``, the
``bpy`` module) the process's one context, on the main thread where background renders run, so
the flag is left off and Blender's **Persistent Data** works (Render > Performance > Final
Render; ``scene.render.use_persistent_data``): with it, Blender keeps this engine and the render
depsgraph from F12 to F12 instead of building and evaluating a copy of the whole scene each
time (0.24 s of every F12 on 2,000 objects, before the engine is even called; Blender refuses
Persistent Data to an engine that asks for a GPU context of its own).

The frame is rendered with the scene's technique and settings at the scene's resolution and
written into the ``Combined`` pass as scene-linear RGBA, so Blender's colour
management and file output apply as for any engine.

Rendered shading: :meth:`view_update` and :meth:`view_draw` (as Blender's Python render
engine template has them) hand over to the overlay's tested code: ``view_update`` notes the
depsgraph's updates exactly as the app handler does (:func:`.overlay.note_updates`: stale
frames, changed meshes), ``view_draw`` is :func:`.overlay.draw_view` in ``ENGINE`` mode for the
region's own view, with the overlay's caches (one renderer per region, idle redraws are a
blit, reduced frames while navigating).  Blender colour-manages the scene-linear frame and
draws its overlays on top, as for any engine.

With Film > Transparent the background is alpha 0 (premultiplied: RGB 0 too), else alpha is 1;
holdouts are alpha 0 (and RGB 0) either way, as in Cycles.

Render Region (Output > Format > Render Region, with or without Crop to Render Region): Blender
hands the engine a result the size of the region; the frame is rendered at the full size and the
region cut out of it (:func:`border_rect`, Blender's own rounding), so a region has exactly the
pixels of that part of a full render.

Errors: anything that goes wrong inside :meth:`~SHADOWTK_RenderEngine.render` (a bad setting,
a refused scene, a failure while writing the result) is reported as an ``ERROR``, which makes
``bpy.ops.render.render`` raise ``RuntimeError`` with that line and saves no image: a failed render
never passes for a blank success.

Work kept between renders (:data:`.state.RENDER_JOB`): one renderer and a mesh cache per scene
and view layer stay from frame to frame and from F12 to F12 (and animation to animation): an
unchanged mesh is neither read again nor uploaded again, a moved object costs its matrix.  What
changed is what Blender's ``depsgraph_update_post`` reported (:meth:`.state.RenderJob.note_updates`),
with geometry fingerprints where no handler could tell (animation frames, undo).  In a window the
renderer's framebuffers are freed at the end of each frame (each render job has its own GPU
context); batches, textures and the CPU caches stay.  Everything is freed when a file is loaded,
the add-on is disabled or Blender exits (:mod:`.lifetime`).
"""

from __future__ import annotations

import bpy
import numpy as np

from . import overlay, request, state


def border_rect(bl_scene, width: int, height: int) -> tuple[int, int, int, int]:
    """The Render Region of a ``width`` x ``height`` render as ``(x, y, w, h)`` pixels, origin at
    the bottom left; the whole frame when no region is set.

    Blender's rule (``render_init_from_main``): each border edge times the render size in float32,
    truncated to an integer; a border of the whole frame is no border."""
    r = bl_scene.render
    if not r.use_border:
        return 0, 0, width, height
    f32 = np.float32
    x0, x1 = int(f32(r.border_min_x) * f32(width)), int(f32(r.border_max_x) * f32(width))
    y0, y1 = int(f32(r.border_min_y) * f32(height)), int(f32(r.border_max_y) * f32(height))
    return x0, y0, x1 - x0, y1 - y0


def combined_pixels(color: np.ndarray, transparent: bool, region: tuple | None = None) -> np.ndarray:
    """The renderer's ``(H, W, 4)`` colour (row 0 at the top, alpha 1 on surfaces, 0 off them) as
    the Combined pass's ``(h * w, 4)`` rows (row 0 at the bottom): premultiplied alpha with
    ``transparent`` (Film > Transparent), else opaque; ``region`` ``(x, y, w, h)`` (bottom-left
    origin, see :func:`border_rect`) cuts out a Render Region."""
    rgba = np.nan_to_num(color[::-1])  # render results store row 0 at the bottom
    if region is not None:
        x, y, w, h = region
        rgba = rgba[y : y + h, x : x + w]
    rgba = np.ascontiguousarray(rgba).reshape(-1, 4)
    holdout = rgba[:, 3] < 0.0  # the composite marks holdouts -1: alpha 0 with or without Film > Transparent
    if transparent:
        rgba[:, 3] = np.clip(rgba[:, 3], 0.0, 1.0)
        rgba[:, :3] *= rgba[:, 3:4]
    else:
        rgba[:, 3] = np.where(holdout, 0.0, 1.0)
    return rgba


class SHADOWTK_RenderEngine(bpy.types.RenderEngine):
    bl_idname = "SHADOW_TOOLKIT"
    bl_label = "Shadow Toolkit"
    bl_use_gpu_context = not bpy.app.background  # background: the main thread's context, Persistent Data allowed
    bl_use_preview = False
    bl_use_postprocess = True

    def render(self, depsgraph):
        # frames this engine rendered before: more than 0 when Blender kept it (Persistent Data)
        self.frames_before = getattr(self, "frames_before", -1) + 1
        bl_scene = depsgraph.scene
        width, height = request.render_size(bl_scene)
        result = self.begin_result(0, 0, width, height)
        try:
            self._render(depsgraph, bl_scene, width, height, result)
        except Exception as exc:  # noqa: BLE001 - the one line reaches the caller (render.render raises it)
            self.report({"ERROR"}, f"Shadow Toolkit: {request.first_line(exc)}")
        finally:
            self.end_result(result)
            if not bpy.app.background:  # a window's render job has its own GPU context: free its framebuffers
                state.RENDER_JOB.release_context()  # while it is current; batches and caches stay

    # -- Rendered shading in the 3D view ---------------------------------------------------------
    def view_update(self, context, depsgraph):
        """The scene or the view changed: note it like the depsgraph app handler (cheap, no GPU work)."""
        overlay.note_updates(depsgraph.scene, depsgraph)

    def view_draw(self, context, depsgraph):
        """Draw the toolkit's frame for this region's view (see :func:`.overlay.view_draw`)."""
        overlay.view_draw(context, depsgraph)

    def _render(self, depsgraph, bl_scene, width, height, result) -> None:
        self.update_stats("Shadow Toolkit", "Syncing scene")
        cache = None
        try:
            renderer, cache = state.RENDER_JOB.frame(
                f"{bl_scene.name}/{depsgraph.view_layer.name}",
                (bl_scene.frame_current, float(bl_scene.frame_subframe)),
                animation=bool(self.is_animation),
            )
            state.RENDER_JOB.note_engine(kept=self.frames_before > 0)
            req = request.build(bl_scene, depsgraph, size=(width, height), cache=cache, kept=cache.kept)
            self.update_progress(0.2)
            self.update_stats("Shadow Toolkit", f"Rendering {bl_scene.shadow_toolkit.technique} at {width}x{height}")
            frame = req.render(renderer)
        except Exception as exc:  # noqa: BLE001 - reported in the render window / console, no traceback
            if cache is not None:  # the next F12 reads the scene afresh
                cache.kept.clear()
            self.report({"ERROR"}, request.first_line(exc))
            return
        self.update_progress(0.9)
        region = border_rect(bl_scene, width, height)
        if region[2:] != (result.resolution_x, result.resolution_y):
            raise RuntimeError(
                f"render region {region[2]}x{region[3]} does not match Blender's result "
                f"{result.resolution_x}x{result.resolution_y}"
            )
        pixels = combined_pixels(frame.color, bl_scene.render.film_transparent, region)
        # foreach_set copies the float32 buffer at once; assigning ``rect`` walks it as a Python sequence
        # (0.22 s at 640x360)
        result.layers[0].passes["Combined"].rect.foreach_set(np.ascontiguousarray(pixels, np.float32).ravel())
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
