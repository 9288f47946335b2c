"""The shadow-map shaders (GPU side): the depth pass, the two visibility passes and the layer copy."""

from __future__ import annotations

import bpy  # noqa: F401  (Blender first: gpu exists only once it is loaded)
import gpu

from ...core import compat, gpu_util
from .iface import (
    CUTOUT_PUSH_CONSTANTS,
    DEPTH_PUSH_CONSTANTS,
    SHADOW_BLOCK_GLSL,
    SLOT_FRAME_GLSL,
    visibility_defines,
    visibility_push_constants,
)

PASS_LIGHTS = 6
"""Most lights one draw of the one-pass visibility shader evaluates (one colour output each)."""


def depth_shader() -> gpu.types.GPUShader:
    def build():
        info = gpu.types.GPUShaderCreateInfo()
        for pc in DEPTH_PUSH_CONSTANTS:
            info.push_constant(*pc)
        info.vertex_in(0, "VEC3", "pos")
        info.vertex_out(gpu_util.interface("sm_depth_iface", ("smooth", "FLOAT", "lin_depth")))
        compat.depth_write(info, "ANY")
        info.fragment_out(0, "VEC4", "out_unused")
        info.vertex_source(gpu_util.shader_source("shadow_map/depth_vert.glsl"))
        info.fragment_source(gpu_util.shader_source("shadow_map/depth_frag.glsl"))
        return info

    return gpu_util.cached_shader("shadow_map_depth", build)


def cutout_depth_shader() -> gpu.types.GPUShader:
    """The depth pass for casters with cut-out materials: UVs in, no depth where the opacity is below
    ``alpha_clip`` (see :attr:`~shadow_addon.core.scene.Material.shadow_cutout`)."""

    def build():
        info = gpu.types.GPUShaderCreateInfo()
        for pc in CUTOUT_PUSH_CONSTANTS:
            info.push_constant(*pc)
        info.sampler(0, "FLOAT_2D", "alpha_tex")
        info.vertex_in(0, "VEC3", "pos")
        info.vertex_in(1, "VEC2", "uv")
        info.vertex_out(
            gpu_util.interface("sm_cutout_iface", ("smooth", "FLOAT", "lin_depth"), ("smooth", "VEC2", "tex_uv"))
        )
        compat.depth_write(info, "ANY")
        info.fragment_out(0, "VEC4", "out_unused")
        info.vertex_source(gpu_util.shader_source("shadow_map/cutout_depth_vert.glsl"))
        info.fragment_source(gpu_util.shader_source("base/alpha_lib.glsl", "shadow_map/cutout_depth_frag.glsl"))
        return info

    return gpu_util.cached_shader("shadow_map_cutout_depth", build)


def visibility_shader(filter_name: str) -> gpu.types.GPUShader:
    """The per-light visibility shader of one filter (compiled per filter: see the shader's FILTER define)."""
    return gpu_util.fullscreen_shader(
        f"shadow_map_visibility_{filter_name}",
        ("shadow_map/visibility_lib.glsl", "shadow_map/visibility_frag.glsl"),
        defines=visibility_defines(filter_name),
        typedefs=[gpu_util.LIGHT_BLOCK_GLSL, SHADOW_BLOCK_GLSL],
        uniform_bufs=[("LightBlock", "light_data"), ("ShadowBlock", "shadow_data")],
        push_constants=visibility_push_constants(filter_name),
        samplers=[("FLOAT_2D", "g_position"), ("FLOAT_2D", "g_normal"), ("DEPTH_2D_ARRAY", "shadow_depth")],
        outputs=[("FLOAT", "out_vis")],
    )


def fused_visibility_shader(
    filter_name: str, lights: int, pcf_mask: int = 0, sampled: bool = True
) -> gpu.types.GPUShader:
    """The one-pass visibility shader of one filter for ``lights`` lights (1..PASS_LIGHTS outputs); pcss:
    ``pcf_mask`` bit i filters the draw's light i with PCF instead (a define, so each light's filter is
    compiled in alone: a run-time choice made llvmpipe pay for PCSS on every light); ``sampled`` False: no
    light of the draw has maps from points of its shape, and that code is left out too."""
    defines = visibility_defines(filter_name) | {
        "PASS_LIGHTS": lights,
        "PCF_MASK": int(pcf_mask),
        "SAMPLED_LIGHTS": int(bool(sampled)),
    }
    return gpu_util.fullscreen_shader(
        f"shadow_map_visibility_fused_{filter_name}_{lights}_{int(pcf_mask)}_{int(bool(sampled))}",
        ("shadow_map/visibility_lib.glsl", "shadow_map/visibility_fused_frag.glsl"),
        defines=defines,
        typedefs=[gpu_util.LIGHT_BLOCK_GLSL, SHADOW_BLOCK_GLSL, SLOT_FRAME_GLSL],
        uniform_bufs=[("LightBlock", "light_data"), ("ShadowBlock", "shadow_data"), ("SlotFrameBlock", "slot_frames")],
        push_constants=visibility_push_constants(filter_name, one_pass=True),
        samplers=[("FLOAT_2D", "g_position"), ("FLOAT_2D", "g_normal"), ("DEPTH_2D_ARRAY", "shadow_depth")],
        outputs=[("FLOAT", f"out_vis{i}") for i in range(lights)],
    )


def copy_shader() -> gpu.types.GPUShader:
    """Copies one R16F screen image into the bound target (a layer of the visibility array)."""
    return gpu_util.fullscreen_shader(
        "shadow_map_copy",
        "shadow_map/copy_frag.glsl",
        samplers=[("FLOAT_2D", "source")],
        outputs=[("FLOAT", "out_vis")],
    )
