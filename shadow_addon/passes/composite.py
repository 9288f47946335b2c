"""Composite pass: shade the G-buffer with every light, shadow visibility and AO.

Techniques hand over screen-space results (a visibility layer per light, an AO image);
this pass is the only place where lighting is computed, so every technique is shaded
the same way and comparisons between them measure shadows, not shading differences.
"""

from __future__ import annotations

import bpy  # noqa: F401  (Blender first: gpu and mathutils exist only once it is loaded)
import gpu

from ..core import gpu_util
from ..core.shader_iface import PushConstants, Uniform
from . import gbuffer

_DUMMY: dict[str, gpu.types.GPUTexture] = gpu_util.register_cache("composite.dummy_textures", {})


PUSH_CONSTANTS = PushConstants(
    Uniform("BOOL", "use_visibility", "a shadow technique ran: multiply each light by its visibility layer"),
    Uniform("BOOL", "use_ao", "an AO technique ran: multiply the lighting by ao_tex"),
    Uniform("VEC3", "background", "linear colour written where no surface is (alpha 0)"),
)
"""The composite's settings, one push constant each."""


def _push_constants(factor: bool) -> PushConstants:
    """The factor variant writes no background (1 off surfaces)."""
    return PUSH_CONSTANTS.without("background") if factor else PUSH_CONSTANTS


def shader(factor: bool = False) -> gpu.types.GPUShader:
    """The composite; ``factor``: its one-pass shadow factor variant (composite/factor_composite_frag.glsl)."""
    return gpu_util.fullscreen_shader(
        "composite_factor_fused" if factor else "composite",
        ("composite/lighting_lib.glsl", f"composite/{'factor_composite' if factor else 'composite'}_frag.glsl"),
        typedefs=[gpu_util.LIGHT_BLOCK_GLSL, gbuffer.EMISSION_BLOCK.glsl()],
        uniform_bufs=[("LightBlock", "light_data"), ("EmissionBlock", "emission_data")],
        push_constants=_push_constants(factor),
        samplers=[
            ("FLOAT_2D", "g_albedo"),
            ("FLOAT_2D", "g_position"),
            ("FLOAT_2D", "g_normal"),
            ("FLOAT_2D_ARRAY", "visibility"),
            ("FLOAT_2D", "ao_tex"),
        ],
        **({"outputs": [("VEC4", "out_factor")]} if factor else {}),
    )


def _dummy(kind: str) -> gpu.types.GPUTexture:
    tex = _DUMMY.get(kind)
    if tex is None:
        if kind == "array":
            tex = gpu.types.GPUTexture((1, 1), layers=1, format="R16F")
        else:
            tex = gpu.types.GPUTexture((1, 1), format="R16F")
        tex.clear(format="FLOAT", value=(1.0,))
        _DUMMY[kind] = tex
    return tex


class Target:
    """The colour target of the composite (linear RGBA16F)."""

    def __init__(self, width: int, height: int):
        self.width, self.height = width, height
        self.color = gpu_util.new_texture((width, height), "composite colour", format="RGBA16F")
        self.framebuffer = gpu.types.GPUFrameBuffer(color_slots=(self.color,))


def run(target: Target, gbuf, light_ubo, background, visibility=None, ao=None, factor_fb=None) -> None:
    """The composite into ``target``; with ``factor_fb`` (a :class:`FactorTarget`'s framebuffer) the shadow factor
    alone, in one pass, into it instead (what :func:`run_factor` makes from two composites)."""
    sh = shader(factor=factor_fb is not None)
    sh.bind()
    sh.uniform_block("light_data", light_ubo)
    sh.uniform_block("emission_data", gbuf.emission_block())
    pcs = _push_constants(factor_fb is not None)
    values = pcs.values(use_visibility=visibility is not None, use_ao=ao is not None, background=tuple(background))
    gpu_util.set_push_constants(sh, pcs, values)
    sh.uniform_sampler("g_albedo", gbuf.albedo)
    sh.uniform_sampler("g_position", gbuf.position)
    sh.uniform_sampler("g_normal", gbuf.normal)
    sh.uniform_sampler("visibility", visibility if visibility is not None else _dummy("array"))
    sh.uniform_sampler("ao_tex", ao if ao is not None else _dummy("2d"))
    fb = factor_fb if factor_fb is not None else target.framebuffer
    gpu_util.draw_fullscreen(sh, fb, (target.width, target.height))


# -- the shadow factor (the viewport's "Shadows over Blender's shading") ------------------------------


def factor_shader() -> gpu.types.GPUShader:
    return gpu_util.fullscreen_shader(
        "composite_factor",
        "composite/factor_frag.glsl",
        samplers=[("FLOAT_2D", "shaded"), ("FLOAT_2D", "plain")],
        outputs=[("VEC4", "out_factor")],
    )


class FactorTarget:
    """What the shadow factor needs besides the composite: the frame without shadows and AO, and the factor."""

    def __init__(self, width: int, height: int):
        self.width, self.height = width, height
        self.plain = Target(width, height)
        self.factor = gpu.types.GPUTexture((width, height), format="R16F")
        self.framebuffer = gpu.types.GPUFrameBuffer(color_slots=(self.factor,))

    def bytes(self) -> int:
        return gpu_util.texture_bytes(self.plain.color) + gpu_util.texture_bytes(self.factor)


def run_factor(ft: FactorTarget, shaded: Target, gbuf, light_ubo, background, shadowed: bool) -> None:
    """Shadow and AO factor per pixel: the composite's luminance over the same composite without them.

    The lit-only frame goes through :func:`run` itself (no visibility, no AO), so the factor
    follows whatever the composite's lighting model is; 1 off surfaces.  ``shadowed`` False
    (no technique gave visibility or AO) makes the factor 1 everywhere without a pass.
    """
    if not shadowed:
        ft.factor.clear(format="FLOAT", value=(1.0,))
        return
    run(ft.plain, gbuf, light_ubo, background)
    sh = factor_shader()
    sh.bind()
    sh.uniform_sampler("shaded", shaded.color)
    sh.uniform_sampler("plain", ft.plain.color)
    gpu_util.draw_fullscreen(sh, ft.framebuffer, (ft.width, ft.height))
