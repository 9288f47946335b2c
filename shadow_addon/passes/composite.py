"""Composite pass: shade the G-buffer with every light, shadow visibility and AO.

Techniques hand over screen-space results (a visibility layer per light, an AO image);
this pass is the only place where lighting is computed, so every technique is shaded
the same way and comparisons between them measure shadows, not shading differences.
"""

from __future__ import annotations

import gpu

from ..core import gpu_util

_DUMMY: dict[str, gpu.types.GPUTexture] = {}


def shader() -> gpu.types.GPUShader:
    def build():
        info = gpu.types.GPUShaderCreateInfo()
        info.typedef_source(gpu_util.LIGHT_BLOCK_GLSL)
        info.uniform_buf(0, "LightBlock", "light_data")
        info.push_constant("IVEC4", "flags")  # x: use visibility, y: use ao
        info.push_constant("VEC4", "background")
        info.sampler(0, "FLOAT_2D", "g_albedo")
        info.sampler(1, "FLOAT_2D", "g_position")
        info.sampler(2, "FLOAT_2D", "g_normal")
        info.sampler(3, "FLOAT_2D_ARRAY", "visibility")
        info.sampler(4, "FLOAT_2D", "ao_tex")
        info.vertex_in(0, "VEC2", "pos")
        info.vertex_out(gpu_util.interface("fullscreen_iface", ("smooth", "VEC2", "uv")))
        info.fragment_out(0, "VEC4", "out_color")
        info.vertex_source(gpu_util.shader_source("composite/fullscreen_vert.glsl"))
        info.fragment_source(gpu_util.shader_source("composite/composite_frag.glsl"))
        return info

    return gpu_util.cached_shader("composite", build)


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


def run(target: Target, gbuf, light_ubo, background, visibility=None, ao=None) -> None:
    sh = shader()
    with target.framebuffer.bind():
        gpu.state.viewport_set(0, 0, target.width, target.height)
        gpu.state.depth_test_set("NONE")
        gpu.state.blend_set("NONE")
        sh.bind()
        sh.uniform_block("light_data", light_ubo)
        sh.uniform_int("flags", (int(visibility is not None), int(ao is not None), 0, 0))
        sh.uniform_float("background", (*background, 0.0))
        sh.uniform_sampler("g_albedo", gbuf.albedo)
        sh.uniform_sampler("g_position", gbuf.position)
        sh.uniform_sampler("g_normal", gbuf.normal)
        sh.uniform_sampler("visibility", visibility if visibility is not None else _dummy("array"))
        sh.uniform_sampler("ao_tex", ao if ao is not None else _dummy("2d"))
        gpu_util.fullscreen_batch(sh).draw(sh)
