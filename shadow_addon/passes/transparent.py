"""Transparency pass: blended surfaces drawn over the composite, sorted back to front by object.

The G-buffer holds one surface per pixel, so a see-through surface cannot be in it.  A blended
material (``Material.blend == "blend"``: Blender's Blended render method, or a constant Alpha below
1 as Cycles shows it) is drawn here instead, after the composite: each object's blended triangles,
objects from the farthest to the nearest (their bounding boxes' centres from the camera), each
depth-tested against the G-buffer's depth and blended premultiplied over the frame.  Sorting by
object, not by fragment: two blended objects that interpenetrate, or one object's own blended
layers, can come out in the wrong order (weighted blended OIT would trade that for an
approximation of every overlap; one sheet of glass or foliage per pixel, the usual case, is exact).

What a blended surface shows: its albedo lit by every light with the composite's lighting model,
unshadowed (the shadow techniques work on the G-buffer's surfaces), plus its emission.  How it
shadows: see ``Material.casts_shadow`` (opaque from ALPHA_THRESHOLD up, none below; an alpha
image cuts the shadow maps' shadow).  docs/addon.md, "Transparency", says the same for users.
"""

from __future__ import annotations

import bpy  # noqa: F401  (Blender first: gpu and mathutils exist only once it is loaded)
import gpu
import mathutils
import numpy as np

from ..core import gpu_util
from ..core.shader_iface import PushConstants, Uniform
from . import gbuffer

FORWARD_PUSH_CONSTANTS = PushConstants(
    Uniform("VEC3", "base_color", "albedo"),
    gbuffer.MODEL,
    gbuffer.IMAGE_MODE,
    Uniform("INT", "surface", "SURFACE_PLAIN, or k >= 1: emits emission_data.emission[k]"),
    Uniform("INT", "use_alpha_tex", "1: the opacity is alpha_tex's at the UVs, 0: opacity"),
    Uniform("FLOAT", "opacity", "the material's constant opacity"),
)
"""One blended draw's settings, one push constant each."""


def shader() -> gpu.types.GPUShader:
    def build():
        info = gpu.types.GPUShaderCreateInfo()
        info.typedef_source(gpu_util.VIEW_BLOCK_GLSL + gpu_util.LIGHT_BLOCK_GLSL + gbuffer.EMISSION_BLOCK.glsl())
        info.uniform_buf(0, "ViewBlock", "view_data")
        info.uniform_buf(1, "LightBlock", "light_data")
        info.uniform_buf(2, "EmissionBlock", "emission_data")
        for pc in FORWARD_PUSH_CONSTANTS:
            info.push_constant(*pc)
        gbuffer.add_surface_stage(info)
        info.fragment_out(0, "VEC4", "out_color")
        info.fragment_source(
            gpu_util.shader_source(
                "base/surface_lib.glsl",
                "base/alpha_lib.glsl",
                "composite/lighting_lib.glsl",
                "transparent/forward_frag.glsl",
            )
        )
        return info

    return gpu_util.cached_shader("transparent_forward", build)


def blended_objects(scene, view) -> list:
    """The objects with blended materials, farthest first (by their world bounding boxes' centres)."""
    objs = [o.instance(i) for o in scene.objects if o.blended for i in range(o.count)]  # each instance sorted
    eye = view.position

    def distance(o):
        lo, hi = o.mesh.bounds
        centre = o.matrix[:3, :3] @ ((lo + hi) / 2.0) + o.matrix[:3, 3]
        return float(np.linalg.norm(centre - eye))

    return sorted(objs, key=distance, reverse=True)


_FRAMEBUFFERS: dict = gpu_util.register_cache("transparent.framebuffers", {})
"""The composite's colour with the G-buffer's depth: the last pair's framebuffer."""


def _framebuffer(target, gbuf):
    key = (id(target.color), id(gbuf.depth))
    fb = _FRAMEBUFFERS.get(key)
    if fb is None:
        _FRAMEBUFFERS.clear()
        fb = _FRAMEBUFFERS[key] = gpu.types.GPUFrameBuffer(depth_slot=gbuf.depth, color_slots=(target.color,))
    return fb


def run(target, gbuf, resources, scene, view, view_ubo, light_ubo) -> int:
    """Draw the blended surfaces of ``scene`` over ``target`` (the composite); returns how many draws."""
    objs = blended_objects(scene, view)
    if not objs:
        return 0
    sh = shader()
    fb = _framebuffer(target, gbuf)
    emitters = {rgb: k for k, rgb in enumerate(gbuf.emitters, start=1)}
    draws = 0
    with fb.bind():
        gpu.state.viewport_set(0, 0, target.width, target.height)
        with gpu_util.draw_state(depth_test="LESS_EQUAL", blend="ALPHA_PREMULT"):
            sh.bind()
            sh.uniform_block("view_data", view_ubo)
            sh.uniform_block("light_data", light_ubo)
            sh.uniform_block("emission_data", gbuf.emission_block())
            for obj in objs:  # draw_state puts the front-facing rule back after a mirrored object
                gpu.state.front_facing_set(bool(np.linalg.det(obj.matrix[:3, :3]) < 0))
                sh.uniform_float("model", mathutils.Matrix(obj.matrix.tolist()))
                for index, batch in resources.gbuffer_batches(gbuffer.shader(), obj.mesh):
                    mat = obj.material(index)
                    if mat is None or mat.blend != "blend":
                        continue
                    _set_material(sh, resources, obj, mat, emitters)
                    batch.draw(sh)
                    draws += 1
    return draws


def _set_material(sh, resources, obj, mat, emitters: dict) -> None:
    gbuffer.bind_albedo(sh, resources, obj, mat)
    sh.uniform_int("surface", emitters.get(gbuffer.emission_key(mat), 0) if mat.emits else 0)
    sh.uniform_int("use_alpha_tex", 1 if mat.alpha_image is not None else 0)
    sh.uniform_float("opacity", float(mat.alpha))
    image = mat.alpha_image
    sh.uniform_sampler("alpha_tex", resources.image_texture(image) if image is not None else gbuffer.dummy_image())
