"""The UI-free renderer: Scene + View + technique settings -> image and data passes.

One :class:`Renderer` lives as long as its caller wants its caches: GPU batches (per mesh
content), render targets (per size) and technique state (shadow-map textures, kernels)
are kept between frames and rebuilt only when what they depend on changes.  Call
:meth:`Renderer.free` (or use it as a context manager) to release everything.  A renderer
its owner forgets is still freed by :func:`~shadow_addon.core.gpu_util.free_all` (every
live renderer is a registered cache), which runs at process exit: a ``gpu`` object must
never outlive Blender's GPU module.
"""

from __future__ import annotations

import weakref
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from ..core import compat, gpu_util
from ..core.gpu_context import ensure_gpu
from ..core.memo import ObjectMemo
from ..passes import composite, gbuffer, transparent
from ..passes.technique import TechniqueResult
from . import instancing, merge
from . import registry as technique_registry


@dataclass
class FrameContext:
    """What a technique gets for one frame."""

    renderer: Renderer
    scene: object
    view: object
    gbuffer: gbuffer.GBuffer
    view_ubo: object
    light_ubo: object
    timer: gpu_util.Timer
    want_passes: bool = False  # read extra data passes back (``TechniqueResult.arrays``) only when asked


@dataclass
class Frame:
    """One rendered frame, every array with row 0 at the top."""

    color: np.ndarray  # (H, W, 4) float32 linear RGB, alpha 1 on surfaces, 0 on background, -1 on holdouts
    technique: str
    settings: dict
    timings: dict
    passes: dict = field(default_factory=dict)  # position, normal, visibility, ao, ...
    images: dict = field(default_factory=dict)  # extra pictures from techniques, (H, W, 3) linear
    info: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)

    def srgb8(self) -> np.ndarray:
        """(H, W, 4) uint8 sRGB image (alpha 255): what the PNG holds."""
        return to_srgb8(self.color)


def to_srgb8(linear_rgba: np.ndarray) -> np.ndarray:
    """Linear RGB to 8-bit sRGB (IEC 61966-2-1 transfer curve), opaque alpha."""
    c = np.clip(np.nan_to_num(linear_rgba[..., :3], nan=0.0), 0.0, 1.0)
    srgb = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)
    out = np.empty(linear_rgba.shape[:2] + (4,), np.uint8)
    out[..., :3] = np.round(srgb * 255.0).astype(np.uint8)
    out[..., 3] = 255
    return out


_LIVE: weakref.WeakSet = weakref.WeakSet()
"""Every Renderer not yet garbage collected (weak: this set keeps none alive)."""


class _LiveRenderers:
    """The live renderers as one :func:`gpu_util.register_cache` entry: ``clear()`` frees each one."""

    def clear(self) -> None:
        for r in list(_LIVE):
            r.free()

    def __len__(self) -> int:
        return sum(1 for r in list(_LIVE) if r.holds_gpu())


gpu_util.register_cache("render.renderers", _LiveRenderers())


class Renderer:
    """Renders frames with the G-buffer, zero or more techniques and the composite."""

    def __init__(self):
        from ..core.resources import Resources

        self.renderer_string = ensure_gpu()
        self.resources = Resources()
        self._gbuffer: gbuffer.GBuffer | None = None
        self._target: composite.Target | None = None
        self._techniques: dict[str, technique_registry.Technique] = {}
        self._factor: composite.FactorTarget | None = None
        self._group = instancing.InstanceGrouper()
        self._merge_memo = ObjectMemo()  # each object's merge facts between frames (merge.merge_scene)
        self.passes_run: Counter = Counter()
        """Passes run (``gbuffer``, each technique, ``composite``, ``factor``); an idle overlay redraw adds none."""
        _LIVE.add(self)
        gpu_util.free_at_exit()

    # -- lifetime -----------------------------------------------------------------------------
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.free()

    def free(self) -> None:
        for tech in self._techniques.values():
            tech.free()
        self._techniques.clear()
        self._group.clear()
        self._merge_memo.clear()
        self.resources.free()
        if self._gbuffer is not None:
            self._gbuffer.free()
        self._gbuffer = self._target = self._factor = None

    def holds_gpu(self) -> bool:
        """Whether any GPU object (targets, batches, technique state) is held now."""
        return bool(self._techniques or len(self.resources) or self._gbuffer is not None)

    # -- helpers ------------------------------------------------------------------------------
    def technique(self, name: str) -> technique_registry.Technique:
        tech = self._techniques.get(name)
        if tech is None:
            tech = technique_registry.REGISTRY[name](self)
            self._techniques[name] = tech
        return tech

    def _targets(self, width: int, height: int):
        max_size = int(gpu_util.gpu.capabilities.max_texture_size_get())
        if not (1 <= width <= max_size and 1 <= height <= max_size):
            raise ValueError(f"image size {width}x{height} is outside 1..{max_size} (the GPU's texture limit)")
        if self._target is None or (self._gbuffer.width, self._gbuffer.height) != (width, height):
            if self._gbuffer is not None:
                self._gbuffer.free()
            self._gbuffer = self._target = None  # a refused allocation (GPUResourceError) leaves none half-made
            self._gbuffer = gbuffer.GBuffer(width, height)
            self._target = composite.Target(width, height)
            self.resources.stats["targets_built"] += 1
        return self._gbuffer, self._target

    @property
    def color_texture(self):
        """The last frame's linear colour (RGBA16F GPUTexture), e.g. for drawing into a viewport."""
        return None if self._target is None else self._target.color

    @property
    def factor_texture(self):
        """The last ``factor=True`` frame's shadow and AO factor (R16F GPUTexture, 1 off surfaces), else None."""
        return None if self._factor is None else self._factor.factor

    def target_bytes(self) -> int:
        """GPU bytes of the frame-size targets (G-buffer and composite colour)."""
        if self._gbuffer is None:
            return 0
        extra = self._factor.bytes() if self._factor is not None else 0
        return self._gbuffer.bytes() + gpu_util.texture_bytes(self._target.color) + extra

    # -- the frame ----------------------------------------------------------------------------
    def render(
        self,
        scene,
        view,
        technique: str | tuple = "none",
        settings: dict | None = None,
        passes: bool = False,
        read_color: bool = True,
        timings: bool = True,
        factor: bool = False,
        color: bool = True,
    ) -> Frame:
        """Render one frame.

        ``technique`` is a name or combination (``"ssao+shadow-map"``) or a tuple of names;
        ``settings`` maps technique name -> its settings (missing keys take defaults).
        With ``passes`` the frame carries ``position``/``normal`` (world, NaN off-surface)
        and each technique's ``visibility``/``ao`` arrays.  With ``factor`` the renderer also
        makes :attr:`factor_texture` (see :func:`composite.run_factor`; ``passes`` then adds
        ``factor`` to the frame's passes); ``color`` False with ``factor``: the factor alone, in one pass
        (``composite/factor_composite_frag.glsl``), and no picture (:attr:`color_texture` keeps the last one;
        with blended objects the picture is made anyway, their layer being part of the factor).
        """
        names = technique_registry.parse_technique(technique) if isinstance(technique, str) else tuple(technique)
        label = technique_registry.technique_label(names)
        resolved = {n: technique_registry.REGISTRY[n].resolve((settings or {}).get(n)) for n in names}
        warnings = list(getattr(scene, "warnings", []))
        scene = self._group(scene)  # copies of one mesh: one instanced object (one draw per pass; instancing.py)
        if not scene.lights:
            warnings.append("the scene has no lights: rendering ambient light only")
        timer = gpu_util.Timer(enabled=timings)
        gbuf, target = self._targets(view.width, view.height)
        view_ubo = gpu_util.view_block(view)
        light_ubo = gpu_util.light_block(scene.lights, scene.ambient)

        self.resources.begin_frame()
        scene = merge.merge_scene(scene, self.resources, self._merge_memo)  # small objects -> buckets (merge.py)
        with timer.section("gbuffer", gbuf.framebuffer):
            gbuffer.run(gbuf, self.resources, scene, view_ubo, view)
        self.passes_run["gbuffer"] += 1
        ctx = FrameContext(self, casters_of(scene), view, gbuf, view_ubo, light_ubo, timer, want_passes=passes)
        results: dict[str, TechniqueResult] = {}
        for n in names:
            results[n] = self.technique(n).run(ctx, resolved[n])
            self.passes_run[n] += 1
            warnings.extend(results[n].info.pop("warnings", []))
        visibility = next((r.visibility for r in results.values() if r.visibility is not None), None)
        ao = next((r.ao for r in results.values() if r.ao is not None), None)
        if visibility is not None and not scene.lights:
            visibility = None
        blended = any(o.blended for o in scene.objects)
        if factor and not color and not blended:  # the factor alone, in one pass (no picture)
            self._render_factor(view, timer, target, gbuf, light_ubo, scene, fused=(visibility, ao))
        else:
            with timer.section("composite", target.framebuffer):
                composite.run(target, gbuf, light_ubo, scene.background, visibility=visibility, ao=ao)
            self.passes_run["composite"] += 1
            if blended:
                with timer.section("transparent", target.framebuffer):
                    transparent.run(target, gbuf, self.resources, scene, view, view_ubo, light_ubo)
                self.passes_run["transparent"] += 1
            if factor:
                shadowed = visibility is not None or ao is not None
                self._render_factor(view, timer, target, gbuf, light_ubo, scene, shadowed)
        self.resources.prune()

        picture = gpu_util.read_texture(target.color) if read_color and not (factor and not color) else None
        frame = Frame(
            color=picture,
            technique=label,
            settings=resolved,
            timings=dict(timer.times),
            info={n: r.info for n, r in results.items()},
            warnings=warnings,
            images={k: v for r in results.values() for k, v in r.images.items()},
        )
        if passes:
            frame.passes.update(self._read_passes(gbuf, results, len(scene.lights), factor))
        frame.timings["total"] = float(sum(v for k, v in frame.timings.items()))
        return frame

    def _render_factor(self, view, timer, target, gbuf, light_ubo, scene, shadowed=True, fused=None) -> None:
        """The viewport's shadow/AO factor (``render(factor=True)``) into :attr:`factor_texture`: from the
        composite in ``target`` and a lit-only one, or with ``fused`` (visibility, AO) in one pass."""
        if self._factor is None or (self._factor.width, self._factor.height) != (view.width, view.height):
            self._factor = composite.FactorTarget(view.width, view.height)
        with timer.section("factor", self._factor.framebuffer):
            if fused is None:
                composite.run_factor(self._factor, target, gbuf, light_ubo, scene.background, shadowed)
            elif fused[0] is None and fused[1] is None:  # no technique darkens anything
                self._factor.factor.clear(format="FLOAT", value=(1.0,))
            else:
                vis, ao = fused
                composite.run(target, gbuf, light_ubo, scene.background, vis, ao, factor_fb=self._factor.framebuffer)
        self.passes_run["factor"] += 1

    def _read_passes(self, gbuf, results: dict, n_lights: int, factor: bool) -> dict:
        """The frame's data passes read back: the G-buffer's, each technique's ``visibility`` / ``ao`` and arrays,
        the factor."""
        out = self.read_gbuffer_passes(gbuf)
        for r in results.values():
            if r.visibility is not None:
                out["visibility"] = read_array(r.visibility, n_lights)
            if r.ao is not None:
                out["ao"] = gpu_util.read_texture(r.ao)
            out.update(r.arrays)
        if factor:
            out["factor"] = gpu_util.read_texture(self._factor.factor)
        return out

    @staticmethod
    def read_gbuffer_passes(gbuf) -> dict:
        """``position``, ``normal`` (world, unit) and ``albedo`` (linear) per pixel, NaN off-surface."""
        pos = gpu_util.read_texture(gbuf.position)
        nor = gpu_util.read_texture(gbuf.normal)
        alb = gpu_util.read_texture(gbuf.albedo)
        hit = pos[..., 3] > 0.0
        position = np.where(hit[..., None], pos[..., :3], np.nan).astype(np.float32)
        n = nor[..., :3]
        n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
        normal = np.where(hit[..., None], n, np.nan).astype(np.float32)
        albedo = np.where(hit[..., None], alb[..., :3], np.nan).astype(np.float32)
        return {"position": position, "normal": normal, "albedo": albedo}


def casters_of(scene):
    """The scene the techniques see: without objects whose every material is too see-through to cast
    a shadow (``SceneObject.casts_shadow``); the scene itself when there are none."""
    if all(o.casts_shadow for o in scene.objects):
        return scene
    import dataclasses

    return dataclasses.replace(scene, objects=[o for o in scene.objects if o.casts_shadow])


def read_array(tex, layers: int) -> np.ndarray:
    """Read a 2D texture array into ``(L, H, W)`` float32, row 0 at the top.

    ``GPUTexture.read()`` on an array returns only layer 0 in Blender 5.0.1, so each layer
    is read through a framebuffer attached to that layer.
    """
    out = np.empty((layers, tex.height, tex.width), np.float32)
    for i in range(layers):
        fb = gpu_util.gpu.types.GPUFrameBuffer(color_slots=(compat.layer_attachment(tex, i),))
        out[i] = gpu_util.read_framebuffer_layer(fb, tex.width, tex.height)
    return out
