"""Live viewport overlay and the engine's Rendered shading: the toolkit's frame in each 3D view.

A ``SpaceView3D`` draw handler (``POST_VIEW``) takes the region's own view and projection
matrices and pixel size, builds the same request as F12 and Render Image
(:func:`.request.build`), renders it and draws it in one of two modes:

- ``SHADOWS`` (default): the renderer's shadow and AO factor ``f`` (:func:`Renderer.render`
  with ``factor=True``) darkens what Blender drew.  The handler runs in Blender's *overlay*
  buffer (premultiplied colour + alpha, composited by the viewport's display shader as
  ``colour * (1 - alpha) + overlay`` after the view transform).  Writing alpha only, with
  ``ALPHA`` blending and a source alpha ``1 - f``, turns a stored alpha ``a`` into
  ``1 - (1 - a) f``: the display then shows Blender's shading times ``f`` beneath Blender's own
  overlays, whose colours are untouched (outlines, wireframes, grid; gizmos and text come later).
- ``REPLACE``: today's picture, the linear result sRGB-encoded (see
  ``gpu_shaders/overlay/blit_frag.glsl``), the same bytes as the PNG of ``scripts/render.py``.

:func:`view_draw` is the render engine's ``view_draw`` (Rendered shading): ``ENGINE`` mode
draws the scene-linear frame into the viewport's colour buffer, and Blender colour-manages it
and draws its overlays on top as for any engine.

Two handlers per 3D view, so the toolkit's passes never wait for Blender's: a ``PRE_VIEW`` handler renders the
region's frame into the renderer's textures before Blender queues its own drawing of the view (Solid or Material
Preview shading), and the ``POST_VIEW`` handler only draws that frame over it (``STATE.stats['prepared']``).  On
llvmpipe a pass that reads a texture another pass drew waits until every queued draw is done: rendered in
``POST_VIEW``, the overlay's first pass waited for Blender's whole Solid view (the orbit bench: the toolkit's draw
28.9 ms a redraw there, 13.7 ms rendered in ``PRE_VIEW``; the overlay 1.23x -> 1.09x Solid's redraw interval).

Caching, so an idle redraw costs a blit:
- frames: :func:`render_key` (size, matrices, technique settings by value, scene generation)
  equal to the region's last one -> the cached textures are drawn again, no pass runs
  (``STATE.stats['blits']``); while the view moves a reduced frame (``navigate_scale``) is drawn
  and a timer refines it once the view stops;
- the scene: a redraw whose :func:`render_key` differs from the view's last one only in the view
  matrices or size (an orbit, a zoom, a resize) reuses that render's core scene, technique names
  and settings (:data:`_REQUESTS`, ``REQUEST_STATS['reused']``) and makes only the new
  :class:`~shadow_addon.core.view.View`: no object, light or material is read from Blender;
- meshes: a :class:`~shadow_addon.bridge.sync.SceneSync` (``state.STATE.sync``) keeps each
  object's welded mesh until the ``depsgraph_update_post`` handler reports that object's
  geometry changed;
- GPU batches: one :class:`~shadow_addon.core.resources.Resources` shared by every view,
  keyed by mesh content (``renderer.resources.stats`` counts builds);
- render targets and technique state: one :class:`Renderer` per region (several 3D views
  at once each keep their own size), so the shadow map's depth pass is reused when only a
  filter setting or the camera changed, and the shadow volumes' silhouettes and volume batches
  when only the camera changed.

Lifetime: every handler lives in :data:`_HANDLES` / :data:`_APP_HANDLERS` and is removed
by :func:`unregister`; :func:`arm` is idempotent and re-run by the ``load_post``
handler (as Screencast Keys does).  Nothing here touches the GPU before the first draw.
"""

from __future__ import annotations

import time
from collections import Counter

import bpy
import gpu
from bpy.app.handlers import persistent

from ..bridge import sync
from ..core import gpu_util
from ..core.view import View
from . import properties, request
from .state import REPORTS, STATE, ViewEntry, add_app_handlers, remove_app_handlers, tag_redraw

ENGINE_ID = "SHADOW_TOOLKIT"
"""The render engine's ``bl_idname`` (:mod:`.engine`), whose Rendered shading replaces the overlay."""

_HANDLES: dict[str, object] = {}
"""Draw handlers added to ``SpaceView3D``, by name."""


# -- the blit ---------------------------------------------------------------------------------------

BLIT_MODES = {"REPLACE": 0, "ENGINE": 1, "SHADOWS": 2}
"""How :func:`blit` writes: the sRGB picture, the scene-linear picture (Rendered shading), the shadow factor."""


def blit_shader() -> gpu.types.GPUShader:
    return gpu_util.fullscreen_shader(
        "overlay_blit",
        "overlay/blit_frag.glsl",
        push_constants=[
            ("BOOL", "srgbTarget"),  # set by Blender from the bound framebuffer
            ("FLOAT", "opacity"),
            ("INT", "mode"),  # BLIT_MODES
        ],
        samplers=[("FLOAT_2D", "image")],
    )


def blit(texture, opacity: float = 1.0, mode: str = "REPLACE") -> None:
    """Draw ``texture`` over the whole current viewport (``gpu_shaders/overlay/blit_frag.glsl``).

    ``REPLACE``: the frame, sRGB, opaque times ``opacity``.  ``ENGINE``: the frame, scene-linear,
    opaque.  ``SHADOWS``: ``texture`` is the factor; only alpha is written, with ``ALPHA``
    blending, so a stored alpha ``a`` becomes ``1 - (1 - a) f`` and the colour stays: in Blender's
    overlay buffer that multiplies the shading beneath by ``f`` and keeps Blender's overlays.
    """
    sh = blit_shader()
    gpu.state.depth_test_set("NONE")
    gpu.state.depth_mask_set(False)
    if mode == "SHADOWS":
        gpu.state.color_mask_set(False, False, False, True)
        gpu.state.blend_set("ALPHA")
    else:
        gpu.state.blend_set("ALPHA" if mode == "REPLACE" and opacity < 1.0 else "NONE")
    try:
        sh.bind()
        sh.uniform_float("opacity", float(opacity))
        sh.uniform_int("mode", BLIT_MODES[mode])
        sh.uniform_sampler("image", texture)
        gpu_util.draw_fullscreen(sh)  # into the region's own framebuffer and viewport
    finally:
        gpu.state.color_mask_set(True, True, True, True)
        gpu.state.blend_set("NONE")


# -- one view -----------------------------------------------------------------------------------------


def _flat(matrix) -> tuple:
    return tuple(float(v) for row in matrix for v in row)


def render_key(bl_scene, depsgraph, width: int, height: int, view_matrix, proj_matrix) -> tuple:
    """Everything a frame depends on: equal keys draw equal pixels, so the cached frame is blitted.

    Size, both matrices, the technique and its settings (by value), the triangle limit, the
    view layer and frame, and :attr:`STATE.generation` (bumped by each depsgraph update, undo,
    file load and toolkit setting change, as Blender reports them to the app handlers).
    """
    settings = bl_scene.shadow_toolkit
    try:
        names = properties.current_technique(settings)
        tech = properties.technique_settings(settings, names)
    except ValueError:
        names, tech = (settings.technique,), {}
    tech_key = repr(sorted((n, sorted(v.items())) for n, v in tech.items()))
    layer = getattr(depsgraph, "view_layer", None)
    return (
        int(width),
        int(height),
        _flat(view_matrix),
        _flat(proj_matrix),
        names,
        tech_key,
        int(settings.max_triangles),
        bl_scene.name,
        getattr(layer, "name", ""),
        int(bl_scene.frame_current),
        STATE.generation,
    )


MAX_REQUESTS = 8
"""Views whose last request :data:`_REQUESTS` keeps (a few 3D views and their engine views)."""

_REQUESTS: dict = {}
"""View key -> (the scene part of its last :func:`render_key`, that render's :class:`~.request.RenderRequest`)."""

REQUEST_STATS: Counter = Counter()
"""Requests ``built`` (:func:`request.build`: the scene read from Blender) and ``reused`` (only the view changed)."""


def scene_key(full_key: tuple) -> tuple:
    """What of a :func:`render_key` the request's scene and settings depend on: all but size and matrices."""
    return full_key[4:]


def _request(bl_scene, depsgraph, width, height, view_matrix, proj_matrix, visible, reuse):
    """The frame's request: the view's last one with a new View when ``reuse`` = ``(view key, scene key)``
    matches what it was built for (only the camera or the size changed), else :func:`request.build`."""
    if reuse is not None:
        hit = _REQUESTS.get(reuse[0])
        if hit is not None and hit[0] == reuse[1]:
            REQUEST_STATS["reused"] += 1
            view = View(width, height, sync.matrix_np(view_matrix), sync.matrix_np(proj_matrix))
            return request.RenderRequest(hit[1].scene, view, hit[1].names, hit[1].settings, (width, height)), True
    req = request.build(
        bl_scene,
        depsgraph,
        size=(width, height),
        view_matrices=(view_matrix, proj_matrix),
        cache=STATE.sync,
        render=False,
        visible=visible,
    )
    REQUEST_STATS["built"] += 1
    if reuse is not None:
        _REQUESTS.pop(reuse[0], None)
        _REQUESTS[reuse[0]] = (reuse[1], req)
        while len(_REQUESTS) > MAX_REQUESTS:
            del _REQUESTS[next(iter(_REQUESTS))]
    return req, False


def render_view(
    bl_scene,
    depsgraph,
    width: int,
    height: int,
    view_matrix,
    proj_matrix,
    key=0,
    factor: bool = False,
    visible=None,
    reuse=None,
    color: bool = True,
):
    """Render the scene for one view into the key's renderer; returns ``(renderer, frame)``.

    ``view_matrix`` (world -> view) and ``proj_matrix`` (view -> clip, OpenGL) are what
    ``RegionView3D.view_matrix`` / ``window_matrix`` hold (or a camera's).  ``factor`` also
    makes the renderer's shadow factor; ``visible(original object)`` is what the viewport shows
    (:func:`viewport_visibility`).  Raises ValueError with a one-line message for a scene the
    overlay refuses.  ``reuse``: ``(view key, scene key)`` lets a redraw where only the view moved take
    the view's last request (:func:`_request`).  ``color`` False (with ``factor``): the factor alone, in one pass.
    """
    req, reused = _request(bl_scene, depsgraph, width, height, view_matrix, proj_matrix, visible, reuse)
    renderer = STATE.renderer(key)
    frame = req.render(renderer, read_color=False, timings=False, factor=factor, color=color)
    if not reused:  # a reused request saw no update since its build, which stored the signature
        STATE.scene_signature = _scene_signature(bl_scene, depsgraph)
    STATE.frames += 1
    STATE.last_info = {
        "technique": frame.technique,
        "warnings": frame.warnings,
        "triangles": sync.triangle_count(req.scene),
        # what this frame's renderer holds on the GPU: its targets and its techniques' textures and buffers
        "gpu_bytes": renderer.target_bytes() + sum(int(i.get("gpu_bytes", 0)) for i in frame.info.values()),
        "cached_items": len(renderer.resources),
    }
    return renderer, frame


def _frame_for(
    bl_scene,
    depsgraph,
    width,
    height,
    view_matrix,
    proj_matrix,
    key,
    factor=True,
    visible=None,
    color=True,
    prepare=False,
):
    """The renderer holding this view's frame: the cached one when nothing changed, else a new render.

    While the view moves (its matrices or size differ from the region's last draw) the frame is
    rendered at ``navigate_scale`` into a second renderer of the region, and the next draw of an
    unchanged view refines it to full size.  ``factor``: the frame needs the shadow factor too (the
    overlay makes it in both modes, so switching the mode is a blit; Rendered shading does not).  ``color``
    False (Shadows over Blender): a reduced frame while the view moves is the factor alone, in one pass (the
    full-size frame that refines it has the picture too).  ``prepare``: the ``PRE_VIEW`` handler's call, whose
    frame the redraw's ``POST_VIEW`` draw then takes as it is (a reduced one too: it is this redraw's).
    """
    view_key = (_flat(view_matrix), _flat(proj_matrix), int(width), int(height))
    entry = STATE.views.get(key)
    full_key = render_key(bl_scene, depsgraph, width, height, view_matrix, proj_matrix)
    prepared = entry is not None and entry.prepared and not prepare
    if entry is not None:
        entry.prepared = False  # a frame prepared for one redraw only
    if entry is not None and entry.render_key == full_key and (entry.scale == 1.0 or prepared):
        renderer = STATE.renderers.get(entry.renderer_key)
        if renderer is not None and (renderer.factor_texture if factor else renderer.color_texture) is not None:
            STATE.renderer(entry.renderer_key)  # most recently used
            if not prepare:
                STATE.stats["prepared" if prepared else "blits"] += 1
            return renderer
    scale = float(bl_scene.shadow_toolkit.navigate_scale)
    moving = entry is not None and entry.view_key != view_key and scale < 1.0
    if moving:
        w, h = max(1, round(width * scale)), max(1, round(height * scale))
        renderer_key = (key, "navigate")
        STATE.stats["navigate_renders"] += 1
        STATE.last_move = time.monotonic()
    else:
        w, h, scale, renderer_key = width, height, 1.0, key
        STATE.stats["refines" if entry is not None and entry.scale < 1.0 else "renders"] += 1
    STATE.views.pop(key, None)  # a failed render leaves no stale entry
    renderer, _ = render_view(
        bl_scene,
        depsgraph,
        w,
        h,
        view_matrix,
        proj_matrix,
        renderer_key,
        factor=factor,
        visible=visible,
        reuse=(key, scene_key(full_key)),
        color=color or not moving,
    )
    STATE.views[key] = ViewEntry(full_key, renderer_key, view_key, scale, prepared=prepare)
    return renderer


def needs_refine(key=0) -> bool:
    """The view's last frame was a reduced one drawn while navigating."""
    entry = STATE.views.get(key)
    return entry is not None and entry.scale < 1.0


def draw_view(
    bl_scene,
    depsgraph,
    width: int,
    height: int,
    view_matrix,
    proj_matrix,
    key=0,
    mode: str | None = None,
    visible=None,
    prepare: bool = False,
) -> bool:
    """Draw one view into the framebuffer bound now; False (and ``STATE.error``) on failure.

    ``mode``: ``SHADOWS`` (the factor over Blender's shading), ``REPLACE`` (the toolkit's
    picture), ``ENGINE`` (Rendered shading: the scene-linear picture); default the scene's
    ``overlay_mode``.  A redraw whose :func:`render_key` is unchanged runs no pass: it draws the
    cached frame again (``STATE.stats['blits']``).  This is the whole draw handler (and the
    engine's ``view_draw``) minus reading ``bpy.context``, so tests call it with an offscreen and
    a camera's matrices.  GPU state the render changes is restored.  ``prepare``: render the frame only (the
    ``PRE_VIEW`` handler), for the next call of the same view to draw.
    """
    settings = bl_scene.shadow_toolkit
    mode = mode or settings.overlay_mode
    # the renderer's passes bind their own targets and change viewport, depth and blend state
    saved = (gpu.state.viewport_get(), gpu.state.depth_test_get(), gpu.state.depth_mask_get(), gpu.state.blend_get())
    try:
        renderer = _frame_for(
            bl_scene,
            depsgraph,
            width,
            height,
            view_matrix,
            proj_matrix,
            key,
            factor=mode != "ENGINE",
            visible=visible,
            color=mode != "SHADOWS",
            prepare=prepare,
        )
        if prepare:
            return True
        gpu.state.viewport_set(*saved[0])
        gpu.state.face_culling_set("NONE")
        texture = renderer.factor_texture if mode == "SHADOWS" else renderer.color_texture
        blit(texture, 1.0 if mode == "ENGINE" else settings.overlay_opacity, mode)
    except Exception as exc:  # noqa: BLE001 - a draw handler must never raise into Blender's drawing
        message = request.first_line(exc)
        if message != STATE.error:
            print(f"Shadow Toolkit overlay: {message}")
        STATE.error = message
        return False
    finally:
        gpu.state.viewport_set(*saved[0])
        gpu.state.face_culling_set("NONE")
        gpu.state.depth_test_set(saved[1])
        gpu.state.depth_mask_set(saved[2])
        gpu.state.blend_set(saved[3])
    STATE.error = None
    return True


REFINE_DELAY = 0.3
"""Seconds without view movement before a reduced navigation frame is refined to full size."""


def _refine_timer():
    """``bpy.app.timers`` callback: redraw the 3D views once the view has stopped moving."""
    wait = STATE.last_move + REFINE_DELAY - time.monotonic()
    if wait > 0.0:
        return wait
    tag_redraw()
    return None


def schedule_refine() -> None:
    """Ask for a full-size redraw once navigation stops (idempotent)."""
    if not bpy.app.timers.is_registered(_refine_timer):
        bpy.app.timers.register(_refine_timer, first_interval=REFINE_DELAY)


def view_draw(context, depsgraph) -> bool:
    """The engine's ``RenderEngine.view_draw``: the region's view in ``ENGINE`` mode, refined after navigation."""
    region, rv3d = context.region, context.region_data
    if region is None or rv3d is None or region.width < 1 or region.height < 1:
        return False
    key = ("engine", region.as_pointer())
    ok = draw_view(
        context.scene,  # the original scene, as the overlay's handler reads it: the same request and caches
        depsgraph,
        region.width,
        region.height,
        rv3d.view_matrix,
        rv3d.window_matrix,
        key=key,
        mode="ENGINE",
        visible=viewport_visibility(context),
    )
    if needs_refine(key):
        schedule_refine()
    return ok


def _overlay_view(context):
    """``(scene, region, rv3d)`` of the 3D view being drawn when the overlay draws there, else None."""
    scene = context.scene
    settings = getattr(scene, "shadow_toolkit", None)
    if settings is None or not settings.overlay:
        return None
    region, rv3d = context.region, context.region_data
    if region is None or rv3d is None or region.width < 1 or region.height < 1:
        return None
    space = context.space_data
    if getattr(getattr(space, "shading", None), "type", "") == "RENDERED" and scene.render.engine == ENGINE_ID:
        return None  # Rendered shading through the engine already shows the toolkit's frame
    return scene, region, rv3d


def _overlay_draw(prepare: bool) -> None:
    """The overlay's two draw handlers: ``PRE_VIEW`` renders the frame (``prepare``), ``POST_VIEW`` draws it."""
    context = bpy.context
    found = _overlay_view(context)
    if found is None:
        return
    scene, region, rv3d = found
    key = region.as_pointer()
    draw_view(
        scene,
        context.evaluated_depsgraph_get(),
        region.width,
        region.height,
        rv3d.view_matrix,
        rv3d.window_matrix,
        key=key,
        visible=viewport_visibility(context),
        prepare=prepare,
    )
    if not prepare and needs_refine(key):
        schedule_refine()


def _prepare_callback() -> None:
    _overlay_draw(prepare=True)


def _draw_callback() -> None:
    _overlay_draw(prepare=False)


def viewport_visibility(context):
    """What this 3D view shows: ``visible_get`` for its view layer and viewport (local view, hidden
    collections and the eye icon included)."""
    view_layer, space = context.view_layer, context.space_data

    def visible(obj) -> bool:
        try:
            return obj.visible_get(view_layer=view_layer, viewport=space)
        except (TypeError, RuntimeError, ReferenceError):  # an object outside this view layer
            return False

    return visible


# -- app handlers ---------------------------------------------------------------------------------------


@persistent
def on_depsgraph_update(scene, depsgraph) -> None:
    """Every depsgraph update: see :func:`note_updates`."""
    note_updates(scene, depsgraph)


def _scene_signature(scene, depsgraph) -> tuple:
    """What a Scene-only update can change for the toolkit: the visible objects and the world."""
    world = scene.world.name if scene.world is not None else None
    return world, tuple(sorted(o.name for o in depsgraph.objects))


def note_updates(scene, depsgraph) -> None:
    """Make every view's cached frame stale when the update can change it, and mark the objects whose
    geometry changed (a Mesh datablock edit marks its users) so only their meshes are read again;
    a material, node tree or image update makes materials be read again.

    An update of the Scene alone is what Blender reports for a change of any scene property (the
    toolkit's own settings included, which the render key holds by value; its geometry and
    transform flags are set then), a selection, and also for hiding or showing an object: such an
    update makes frames stale only when the visible objects or the world differ from what the last
    render (or Scene-only update) saw.  The app handler
    and the engine's ``view_update`` both call this (twice for one update is harmless).
    """
    updates = list(depsgraph.updates)
    scene_only = all(isinstance(u.id, bpy.types.Scene) for u in updates)
    if scene_only:  # the signature is read only then: no cost while objects are dragged or played back
        signature = _scene_signature(scene, depsgraph)
        if signature != STATE.scene_signature:
            STATE.generation += 1
        STATE.scene_signature = signature
    else:
        STATE.generation += 1  # each render stores the signature it saw (render_view)
    changed, meshes, shading = set(), set(), False
    for update in updates:
        ident = update.id
        if isinstance(ident, bpy.types.Object):
            if update.is_updated_geometry:
                changed.add(ident.original.name)
        elif isinstance(ident, bpy.types.Mesh):
            meshes.add(ident.original.name)
        elif isinstance(ident, (bpy.types.Material, bpy.types.NodeTree, bpy.types.Image)):
            shading = True
    if shading:  # a material, node tree or image edit: read materials again
        STATE.sync.mark_materials()
    if meshes:
        for obj in scene.objects:
            if obj.type == "MESH" and obj.data is not None and obj.data.name in meshes:
                changed.add(obj.name)
    if changed:
        STATE.sync.mark(changed)
        REPORTS.mark(changed)


@persistent
def on_load_post(*_args) -> None:
    """A new file: forget every mesh of the old one and make sure the draw handler is armed."""
    STATE.sync.clear()
    STATE.generation += 1
    _REQUESTS.clear()
    REPORTS.clear()
    STATE.error = None
    arm()


@persistent
def on_undo(*_args) -> None:
    """Undo/redo swaps datablocks under unchanged names: re-read every mesh on the next draw."""
    STATE.sync.mark_all()
    STATE.generation += 1
    _REQUESTS.clear()
    REPORTS.clear()


_APP_HANDLERS = (
    ("depsgraph_update_post", on_depsgraph_update),
    ("load_post", on_load_post),
    ("undo_post", on_undo),
    ("redo_post", on_undo),
)


def arm() -> None:
    """Add the draw handlers (once)."""
    for name, callback, stage in (("prepare", _prepare_callback, "PRE_VIEW"), ("draw", _draw_callback, "POST_VIEW")):
        if name not in _HANDLES:
            _HANDLES[name] = bpy.types.SpaceView3D.draw_handler_add(callback, (), "WINDOW", stage)


def register() -> None:
    arm()
    add_app_handlers(_APP_HANDLERS)


def unregister() -> None:
    remove_app_handlers(_APP_HANDLERS)
    for name in ("prepare", "draw"):
        handle = _HANDLES.pop(name, None)
        if handle is not None:
            bpy.types.SpaceView3D.draw_handler_remove(handle, "WINDOW")
    if bpy.app.timers.is_registered(_refine_timer):
        bpy.app.timers.unregister(_refine_timer)
    STATE.free()
    _REQUESTS.clear()
    REPORTS.clear()
