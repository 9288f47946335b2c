"""Live viewport overlay: each 3D view renders the scene through the toolkit's renderer.

A ``SpaceView3D`` draw handler (``POST_PIXEL``) takes the region's own view and
projection matrices and pixel size, builds the same request as F12 and Render Image
(:func:`.request.build`), renders it, and blits the linear result into the region with sRGB encoding (see
``gpu_shaders/overlay/blit_frag.glsl``), so the viewport shows the same bytes the PNG of
``scripts/render.py`` holds for the same view.

Caching, so an idle redraw rebuilds nothing:
- meshes: a :class:`~shadow_addon.bridge.sync.SceneSync` (``state.STATE.sync``) keeps each
  object's welded mesh until the ``depsgraph_update_post`` handler reports that object's
  geometry changed;
- GPU batches: one :class:`~shadow_addon.core.resources.Resources` shared by every view,
  keyed by mesh content (``renderer.resources.stats`` counts builds);
- render targets and technique state: one :class:`Renderer` per region (several 3D views
  at once each keep their own size).

Lifetime: every handler lives in :data:`_HANDLES` / :data:`_APP_HANDLERS` and is removed
by :func:`unregister`; :func:`arm` is idempotent and re-run by the ``load_post``
handler (as Screencast Keys does).  Nothing here touches the GPU before the first draw.
"""

from __future__ import annotations

import bpy
import gpu
from bpy.app.handlers import persistent

from ..bridge import sync
from ..core import gpu_util
from . import request
from .state import REPORTS, STATE

_HANDLES: dict[str, object] = {}
"""Draw handlers added to ``SpaceView3D``, by name."""


# -- the blit ---------------------------------------------------------------------------------------


def blit_shader() -> gpu.types.GPUShader:
    return gpu_util.fullscreen_shader(
        "overlay_blit",
        "overlay/blit_frag.glsl",
        push_constants=[
            ("BOOL", "srgbTarget"),  # set by Blender from the bound framebuffer
            ("FLOAT", "opacity"),
        ],
        samplers=[("FLOAT_2D", "image")],
    )


def blit(texture, opacity: float = 1.0) -> None:
    """Draw ``texture`` over the whole current viewport."""
    sh = blit_shader()
    gpu.state.depth_test_set("NONE")
    gpu.state.depth_mask_set(False)
    gpu.state.blend_set("ALPHA" if opacity < 1.0 else "NONE")
    sh.bind()
    sh.uniform_float("opacity", float(opacity))
    sh.uniform_sampler("image", texture)
    gpu_util.draw_fullscreen(sh)  # into the region's own framebuffer and viewport
    gpu.state.blend_set("NONE")


# -- one view -----------------------------------------------------------------------------------------


def render_view(bl_scene, depsgraph, width: int, height: int, view_matrix, proj_matrix, key: int = 0, visible=None):
    """Render the scene for one view into the key's renderer; returns ``(renderer, frame)``.

    ``view_matrix`` (world -> view) and ``proj_matrix`` (view -> clip, OpenGL) are what
    ``RegionView3D.view_matrix`` / ``window_matrix`` hold (or a camera's).  Raises
    ValueError with a one-line message for a scene the overlay refuses.
    """
    req = request.build(
        bl_scene,
        depsgraph,
        size=(width, height),
        view_matrices=(view_matrix, proj_matrix),
        cache=STATE.sync,
        render=False,
        visible=visible,
    )
    renderer = STATE.renderer(key)
    frame = req.render(renderer, read_color=False, timings=False)
    STATE.frames += 1
    STATE.last_info = {
        "technique": frame.technique,
        "warnings": frame.warnings,
        "triangles": sync.triangle_count(req.scene),
    }
    return renderer, frame


def draw_view(
    bl_scene, depsgraph, width: int, height: int, view_matrix, proj_matrix, key: int = 0, visible=None
) -> bool:
    """Render and blit one view into the framebuffer bound now; False (and ``STATE.error``) on failure.

    This is the whole draw handler minus reading ``bpy.context``, so tests call it with
    an offscreen and a camera's matrices.  GPU state the render changes is restored.
    """
    settings = bl_scene.shadow_toolkit
    # the renderer's passes bind their own targets and change viewport, depth and blend state
    saved = (gpu.state.viewport_get(), gpu.state.depth_test_get(), gpu.state.depth_mask_get(), gpu.state.blend_get())
    try:
        renderer, _ = render_view(bl_scene, depsgraph, width, height, view_matrix, proj_matrix, key, visible)
        gpu.state.viewport_set(*saved[0])
        gpu.state.face_culling_set("NONE")
        blit(renderer.color_texture, settings.overlay_opacity)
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


def _draw_callback() -> None:
    context = bpy.context
    scene = context.scene
    settings = getattr(scene, "shadow_toolkit", None)
    if settings is None or not settings.overlay:
        return
    region, rv3d = context.region, context.region_data
    if region is None or rv3d is None or region.width < 1 or region.height < 1:
        return
    draw_view(
        scene,
        context.evaluated_depsgraph_get(),
        region.width,
        region.height,
        rv3d.view_matrix,
        rv3d.window_matrix,
        key=region.as_pointer(),
        visible=viewport_visibility(context),
    )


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
    """Mark the objects whose geometry changed (a Mesh datablock edit marks its users), and
    re-read materials after a material, node tree or image changed."""
    changed, meshes, shading = set(), set(), False
    for update in depsgraph.updates:
        ident = update.id
        if isinstance(ident, bpy.types.Object):
            if update.is_updated_geometry:
                changed.add(ident.original.name)
        elif isinstance(ident, bpy.types.Mesh):
            meshes.add(ident.original.name)
        elif isinstance(ident, (bpy.types.Material, bpy.types.NodeTree, bpy.types.Image)):
            shading = True
    if shading:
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
    REPORTS.clear()
    STATE.error = None
    arm()


@persistent
def on_undo(*_args) -> None:
    """Undo/redo swaps datablocks under unchanged names: re-read every mesh on the next draw."""
    STATE.sync.mark_all()
    REPORTS.clear()


_APP_HANDLERS = (
    ("depsgraph_update_post", on_depsgraph_update),
    ("load_post", on_load_post),
    ("undo_post", on_undo),
    ("redo_post", on_undo),
)


def arm() -> None:
    """Add the draw handler (once)."""
    if "draw" not in _HANDLES:
        _HANDLES["draw"] = bpy.types.SpaceView3D.draw_handler_add(_draw_callback, (), "WINDOW", "POST_PIXEL")


def register() -> None:
    arm()
    for name, fn in _APP_HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if fn not in handlers:
            handlers.append(fn)


def unregister() -> None:
    for name, fn in _APP_HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        while fn in handlers:
            handlers.remove(fn)
    handle = _HANDLES.pop("draw", None)
    if handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(handle, "WINDOW")
    STATE.free()
    REPORTS.clear()
