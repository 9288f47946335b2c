"""Composite pass: shade the G-buffer with every light, shadow visibility and AO.

Techniques hand over screen-space results (a visibility layer per light, an AO image);
this pass is the only place where lighting is computed, so every technique is shaded
the same way and comparisons between them measure shadows, not shading differences.
"""

from __future__ import annotations

import gpu

from ..core import gpu_util

_DUMMY: dict[str, gpu.types.GPUTexture] = {}


PUSH_CONSTANTS = (
    ("BOOL", "use_visibility"),  # a shadow technique ran: multiply each light by its visibility layer
    ("BOOL", "use_ao"),  # an AO technique ran: multiply the lighting by ao_tex
    ("VEC3", "background"),  # linear colour written where no surface is (alpha 0)
)
"""The composite's settings, one push constant each."""


def shader() -> gpu.types.GPUShader:
    return gpu_util.fullscreen_shader(
        "composite",
        "composite/composite_frag.glsl",
        typedefs=gpu_util.LIGHT_BLOCK_GLSL,
        uniform_bufs=[("LightBlock", "light_data")],
        push_constants=PUSH_CONSTANTS,
        samplers=[
            ("FLOAT_2D", "g_albedo"),
            ("FLOAT_2D", "g_position"),
            ("FLOAT_2D", "g_normal"),
            ("FLOAT_2D_ARRAY", "visibility"),
            ("FLOAT_2D", "ao_tex"),
        ],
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
        self.color = gpu.types.GPUTexture((width, height), format="RGBA16F")
        self.framebuffer = gpu.types.GPUFrameBuffer(color_slots=(self.color,))


def run(target: Target, gbuf, light_ubo, background, visibility=None, ao=None) -> None:
    sh = shader()
    sh.bind()
    sh.uniform_block("light_data", light_ubo)
    values = {"use_visibility": visibility is not None, "use_ao": ao is not None, "background": tuple(background)}
    gpu_util.set_push_constants(sh, PUSH_CONSTANTS, values)
    sh.uniform_sampler("g_albedo", gbuf.albedo)
    sh.uniform_sampler("g_position", gbuf.position)
    sh.uniform_sampler("g_normal", gbuf.normal)
    sh.uniform_sampler("visibility", visibility if visibility is not None else _dummy("array"))
    sh.uniform_sampler("ao_tex", ao if ao is not None else _dummy("2d"))
    gpu_util.draw_fullscreen(sh, target.framebuffer, (target.width, target.height))
