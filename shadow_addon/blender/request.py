"""One Blender request path: a scene and a view (camera or viewport) -> what the renderer needs.

F12 (the render engine), Render Image, Compare with Reference and the viewport overlay all
turn Blender state into the same five things: the core scene, the view, the technique
combination, its settings and the size.  :func:`build` does it for every one of them, so
they agree on the render size, on validation and on their error messages.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..bridge import sync
from ..core.view import View
from ..render import registry as technique_registry
from . import properties


class RequestError(ValueError):
    """The Blender scene cannot be rendered as asked; the message is the one line to report."""


@dataclass
class RenderRequest:
    """What one render of a Blender scene needs (the core's own types, no Blender data)."""

    scene: object  # core.scene.Scene
    view: View
    names: tuple[str, ...]  # technique combination, shadow first
    settings: dict  # technique name -> its settings as the panel holds them
    size: tuple[int, int]

    def render(self, renderer, **kwargs):
        """Render with ``renderer`` (``Renderer.render``'s keyword arguments pass through)."""
        return renderer.render(self.scene, self.view, self.names, self.settings, **kwargs)


def render_size(bl_scene, scale: float = 1.0) -> tuple[int, int]:
    """The size Blender renders the scene at (:func:`~shadow_addon.bridge.sync.render_size`), times ``scale``."""
    width, height = sync.render_size(bl_scene)
    if scale != 1.0:
        width, height = max(1, round(width * scale)), max(1, round(height * scale))
    return width, height


def build(
    bl_scene,
    depsgraph,
    size: tuple[int, int] | None = None,
    view_matrices=None,
    cache=None,
    scale: float = 1.0,
    require_objects: bool = False,
    render: bool = True,
    visible=None,
    kept=None,
) -> RenderRequest:
    """The request for the scene camera (default) or a viewport's ``(view_matrix, window_matrix)``.

    ``size`` defaults to :func:`render_size`; ``cache`` is a :class:`~shadow_addon.bridge.sync.SceneSync`
    that keeps unchanged meshes (the overlay's).  ``render`` reads the scene as F12 does (no
    ``hide_render`` objects, no holdouts); the overlay passes ``render=False`` and a ``visible``
    test of what its viewport shows.  Raises :class:`RequestError` with one line for a
    missing camera, an unknown technique or bad settings, a scene above the triangle limit and,
    with ``require_objects``, a scene with nothing to draw.  ``kept`` (a
    :class:`~shadow_addon.bridge.incremental.KeptScene`, F12 on a kept depsgraph): the last scene again,
    its moved objects placed anew, when ``depsgraph.updates`` says only that changed.
    """
    settings = bl_scene.shadow_toolkit
    try:
        names = properties.current_technique(settings)
        tech_settings = properties.technique_settings(settings, names)
        for n in names:  # validate before any mesh is read
            technique_registry.REGISTRY[n].resolve(tech_settings.get(n))
    except ValueError as exc:
        raise RequestError(str(exc)) from None
    if view_matrices is None and bl_scene.camera is None:
        raise RequestError("no active camera: add one (or the demo scene) and make it the scene camera")
    width, height = size or render_size(bl_scene, scale)
    key = (bl_scene.name, depsgraph.view_layer.name, bl_scene.frame_current, float(bl_scene.frame_subframe))
    key += (width, height, render, int(settings.max_triangles), view_matrices is None)
    scene = kept.take(key, depsgraph.updates) if kept is not None else None
    if scene is None:
        origins = [] if kept is not None else None
        try:
            scene = sync.scene_from_blender(
                bl_scene,
                depsgraph,
                width,
                height,
                cache=cache,
                max_triangles=settings.max_triangles,
                render=render,
                visible=visible,
                origins=origins,
            )
        except sync.SceneTooLarge as exc:
            raise RequestError(
                f"{exc}: raise the Triangle Limit in the panel" if settings.max_triangles else str(exc)
            ) from None
        if kept is not None:
            kept.keep(key, scene, origins)
    if require_objects and not scene.objects:
        raise RequestError("nothing to render: the scene has no visible mesh objects")
    if view_matrices is None:
        view = scene.camera.view(width, height)
    else:
        view = View(width, height, sync.matrix_np(view_matrices[0]), sync.matrix_np(view_matrices[1]))
    return RenderRequest(scene, view, names, tech_settings, (width, height))


def first_line(exc: BaseException) -> str:
    """The one line a report shows for an exception (its first line, else its type)."""
    text = str(exc)
    return text.splitlines()[0] if text else type(exc).__name__
