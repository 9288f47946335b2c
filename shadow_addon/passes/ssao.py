"""Screen-space ambient occlusion: the original's hemisphere kernel and a horizon-based mode.

Reads the frame's G-buffer (world position and normal; view space through the view
UBO) and returns an AO texture (1 = open) that the composite multiplies into every
light and the ambient term.  Passes, each timed:

``ssao``          raw AO at the AO resolution: ``hemisphere`` (the original's normal-
                  oriented kernel with range check, :data:`KERNEL_LIMIT` samples at most,
                  kept in a uniform buffer) or ``horizon`` (GTAO slices with an analytic
                  cosine-weighted integral);
``ssao_blur``     ``box`` (the original's 4x4 average over one noise tile) or
                  ``bilateral`` (the same window, weighted by tangent-plane distance and
                  normal similarity: no halos across silhouettes); ``none`` skips it;
``ssao_upsample`` only at half resolution: joint bilateral upsampling to full size.

Half resolution renders AO for every second G-buffer texel in x and y (the full-size
G-buffer is read directly, so nothing is downsampled) and upsamples edge-aware.

What is cached on the technique and rebuilt only when its inputs change: the sample
kernel UBO (``samples``, ``seed``), the rotation-noise texture (``noise``, ``seed``),
the AO render targets (frame size, ``half_res``).  ``builds`` counts each rebuild.
Radius, bias, mode and blur are push constants or shader variants: changing them
rebuilds nothing.
"""

from __future__ import annotations

import math
from collections import Counter

import gpu
import numpy as np

from ..core import gpu_util
from ..core.settings import Setting
from .technique import Technique, TechniqueResult

KERNEL_LIMIT = 256
"""Most hemisphere samples per pixel (the kernel UBO holds this many vec4: 4 KiB, std140).

It also bounds the horizon mode's depth taps per pixel (slices x steps x 2)."""

NOISE_LIMIT = 64
"""Largest side of the tiled rotation-noise texture."""

MODES = ("hemisphere", "horizon")
BLURS = ("none", "box", "bilateral")

KERNEL_BLOCK_GLSL = f"""
#define KERNEL_LIMIT {KERNEL_LIMIT}
struct KernelBlock {{
  vec4 samples[KERNEL_LIMIT];  /* xyz: hemisphere sample in the tangent frame (z along the normal), w unused */
}};
"""


# -- sample data (CPU, seeded) --------------------------------------------------------------------


def hemisphere_kernel(samples: int, seed: int = 0) -> np.ndarray:
    """The original's kernel: ``samples`` points in the +Z unit hemisphere, (samples, 3) float32.

    Directions are uniform in the box x, y in [-1, 1], z in [0, 1], normalised (the
    original's distribution); sample ``i`` has length ``lerp(0.1, 1, (i / samples)^2)``:
    quadratic scaling, so more samples lie close to the origin, where occluders matter
    most.  The tutorial version of the original also multiplied each length by a random
    factor in [0, 1), which halves the kernel's mean reach (about 0.27 of the radius):
    contact shadows a radius away then barely register, and the correlation with the
    ray-traced reference at the same radius dropped (suzanne 0.82 -> 0.86 without it,
    teapot 0.75 -> 0.87), so lengths follow the quadratic ramp alone.  Seeded: the same
    arguments give the same kernel on every run.
    """
    rng = np.random.default_rng(seed)
    d = np.stack(
        [rng.random(samples) * 2.0 - 1.0, rng.random(samples) * 2.0 - 1.0, rng.random(samples)],
        axis=-1,
    )
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    t = np.arange(samples, dtype=np.float64) / samples
    d *= (0.1 + 0.9 * t * t)[:, None]
    return d.astype(np.float32)


def rotation_noise(side: int, seed: int = 0) -> np.ndarray:
    """The tiled noise, (side, side, 4) float32.

    ``xy``: the original's random rotation vectors (uniform in [-1, 1]^2, z = 0), which
    turn the hemisphere kernel about the normal; ``b``, ``a``: step jitter and slice
    rotation of the horizon mode, each a random permutation of the stratified values
    ``(k + 0.5) / side^2`` so one noise tile covers [0, 1) evenly and the tile-sized blur
    averages every offset once.
    """
    rng = np.random.default_rng(seed + 0x55A0)
    count = side * side
    out = np.zeros((side, side, 4), np.float32)
    out[..., :2] = (rng.random((side, side, 2)) * 2.0 - 1.0).astype(np.float32)
    strata = (np.arange(count) + 0.5) / count
    out[..., 2] = rng.permutation(strata).reshape(side, side)
    out[..., 3] = rng.permutation(strata).reshape(side, side)
    return out


def horizon_layout(samples: int) -> tuple[int, int]:
    """``(slices, steps)`` of the horizon mode for a budget of ``samples`` depth taps per pixel.

    Each slice marches ``steps`` taps to both sides, so ``slices * steps * 2 <= samples``;
    slices and steps grow together (16 -> 2 x 4, 32 -> 3 x 5, 64 -> 4 x 8).
    """
    slices = max(1, round(math.sqrt(samples / 4.0)))
    steps = max(1, samples // (2 * slices))
    return slices, steps


# -- shaders ----------------------------------------------------------------------------------------


def _ssao_shader(key: str, stage: str, third_sampler: str, *, push_constants, defines=None, kernel=False):
    """One SSAO pass: ``ssao_common.glsl`` + ``ssao/<stage>_frag.glsl``, the view block, the
    G-buffer position and normal, and one more sampler; ``kernel`` adds the hemisphere block."""
    return gpu_util.fullscreen_shader(
        key,
        ["ssao/ssao_common.glsl", f"ssao/{stage}_frag.glsl"],
        defines=defines,
        typedefs=[gpu_util.VIEW_BLOCK_GLSL, KERNEL_BLOCK_GLSL if kernel else ""],
        uniform_bufs=[("ViewBlock", "view_data")] + ([("KernelBlock", "kernel_data")] if kernel else []),
        push_constants=push_constants,
        samplers=[("FLOAT_2D", "g_position"), ("FLOAT_2D", "g_normal"), ("FLOAT_2D", third_sampler)],
        outputs=[("FLOAT", "out_ao")],
    )


_AO_SCALE = ("INT", "ao_scale")  # G-buffer texels per AO pixel along x and y: 1 full resolution, 2 half
_NOISE_SIDE = ("INT", "noise_side")  # side of the tiled rotation-noise texture, AO pixels
_RADIUS = ("FLOAT", "radius")  # occlusion radius, world units

PUSH_CONSTANTS = {
    "hemisphere": (
        _AO_SCALE,
        ("INT", "kernel_size"),  # hemisphere samples per pixel: entries of kernel_data used
        _NOISE_SIDE,
        _RADIUS,
        ("FLOAT", "bias"),  # a sample is occluded by a surface this much nearer the camera, world units
    ),
    "horizon": (
        _AO_SCALE,
        ("INT", "slices"),  # slice planes through the view vector per pixel
        ("INT", "steps"),  # depth samples per slice and side (see horizon_layout)
        _NOISE_SIDE,
        _RADIUS,
    ),
    "blur": (
        _AO_SCALE,
        ("INT", "blur_side"),  # side of the square blur window, AO pixels (one noise tile)
    ),
    "upsample": (_AO_SCALE,),
}
"""The settings each SSAO shader reads, one push constant each, by mode or filter stage;
:meth:`SSAO.run` fills every shader's from one dict of values."""


def _ao_shader(mode: str) -> gpu.types.GPUShader:
    return _ssao_shader(
        f"ssao_{mode}", mode, "noise_tex", kernel=mode == "hemisphere", push_constants=PUSH_CONSTANTS[mode]
    )


def _filter_shader(stage: str, bilateral: bool = False) -> gpu.types.GPUShader:
    """``stage`` 'blur' (box or bilateral variant) or 'upsample'."""
    return _ssao_shader(
        f"ssao_{stage}" + ("_bilateral" if bilateral else ""),
        stage,
        "ao_raw" if stage == "blur" else "ao_low",
        defines={"BILATERAL": None} if bilateral else None,
        push_constants=PUSH_CONSTANTS[stage],
    )


# -- render targets -----------------------------------------------------------------------------------


class _Targets:
    """AO textures of one frame size: raw and blurred at AO resolution, full-size output when halved."""

    def __init__(self, width: int, height: int, half_res: bool):
        self.scale = 2 if half_res else 1
        self.width, self.height = width, height
        self.ao_width, self.ao_height = -(-width // self.scale), -(-height // self.scale)
        size = (self.ao_width, self.ao_height)
        self.raw = gpu_util.new_texture(size, "SSAO raw", format="R16F")
        self.blurred = gpu_util.new_texture(size, "SSAO blurred", format="R16F")
        self.raw_fb = gpu.types.GPUFrameBuffer(color_slots=(self.raw,))
        self.blurred_fb = gpu.types.GPUFrameBuffer(color_slots=(self.blurred,))
        self.full = self.full_fb = None
        if half_res:
            self.full = gpu_util.new_texture((width, height), "SSAO full size", format="R16F")
            self.full_fb = gpu.types.GPUFrameBuffer(color_slots=(self.full,))

    def bytes(self) -> int:
        textures = [t for t in (self.raw, self.blurred, self.full) if t is not None]
        return sum(gpu_util.texture_bytes(t) for t in textures)


def _upsample_nearest(a: np.ndarray, height: int, width: int, scale: int) -> np.ndarray:
    """Half-resolution (row 0 at the top) array to full size: each pixel takes its AO texel."""
    if scale == 1:
        return a
    # row r from the top is GL row height-1-r, whose AO texel row is (height-1-r)//scale from the bottom
    gl_rows = (height - 1 - np.arange(height)) // scale
    rows = a.shape[0] - 1 - gl_rows
    cols = np.arange(width) // scale
    return a[rows[:, None], cols[None, :]]


# -- the technique ------------------------------------------------------------------------------------


class SSAO(Technique):
    """Screen-space ambient occlusion (``--technique ssao``)."""

    name = "ssao"
    kind = "ao"
    cli_title = "ssao"
    SETTINGS = (
        Setting(
            "mode",
            "hemisphere",
            "hemisphere kernel (the original) or horizon-based (GTAO)",
            choices=MODES,
            flag="--ao-mode",
            trades="Horizon-based is more accurate per sample; hemisphere is the original method",
        ),
        Setting(
            "samples",
            64,
            "samples (depth taps) per pixel",
            min=1,
            max=KERNEL_LIMIT,
            flag="--ao-samples",
            metavar="N",
            trades="More samples: less noise, proportionally more time",
        ),
        Setting(
            "radius",
            0.5,
            "occlusion radius in world units",
            min=0.0,
            min_exclusive=True,
            flag="--ao-radius",
            metavar="R",
            trades="Larger radius: wider, darker occlusion, more cache misses and haloing",
        ),
        Setting(
            "bias",
            0.025,
            "depth bias against self-occlusion, below the radius",
            min=0.0,
            flag="--ao-bias",
            metavar="X",
            trades="More bias: less self-occlusion, loses fine creases",
        ),
        Setting(
            "noise",
            4,
            "rotation-noise texture side",
            min=1,
            max=NOISE_LIMIT,
            flag="--ao-noise",
            metavar="N",
            trades="Larger noise tile: less banding, needs a wider blur",
        ),
        Setting(
            "blur",
            "bilateral",
            "blur after the AO pass",
            choices=BLURS,
            flag="--ao-blur",
            trades="Bilateral keeps silhouettes sharp; box is cheaper but bleeds across edges",
        ),
        Setting(
            "half_res",
            False,
            "compute AO at half resolution, then upsample",
            flag="--ao-half-res",
            trades="Half resolution: about 4x fewer AO pixels, small loss at edges",
        ),
        Setting("seed", 0, "random seed of the kernel and noise", trades="Same seed, same image"),
    )

    def __init__(self, renderer):
        super().__init__(renderer)
        self.builds: Counter = Counter()
        self._kernel_key = self._kernel = None
        self._noise_key = self._noise = None
        self._targets_key = self._targets = None

    # -- settings -------------------------------------------------------------------------------
    @classmethod
    def check(cls, settings: dict) -> dict:
        if settings["mode"] == "horizon" and settings["samples"] < 2:
            raise ValueError("ssao: horizon mode needs at least 2 samples (one step to each side)")
        if settings["bias"] >= settings["radius"]:
            raise ValueError(f"ssao: bias must be in [0, radius={settings['radius']:g}), got {settings['bias']!r}")
        return settings

    # -- cached GPU state ---------------------------------------------------------------------------
    def _kernel_ubo(self, samples: int, seed: int):
        key = (samples, seed)
        if self._kernel_key != key:
            data = np.zeros((KERNEL_LIMIT, 4), np.float32)
            data[:samples, :3] = hemisphere_kernel(samples, seed)
            self._kernel = gpu.types.GPUUniformBuf(data.tobytes())
            self._kernel_key = key
            self.builds["kernel"] += 1
        return self._kernel

    def _noise_texture(self, side: int, seed: int):
        key = (side, seed)
        if self._noise_key != key:
            data = rotation_noise(side, seed)
            buf = gpu.types.Buffer("FLOAT", data.size, data.ravel().tolist())
            self._noise = gpu.types.GPUTexture((side, side), format="RGBA32F", data=buf)
            self._noise_key = key
            self.builds["noise"] += 1
        return self._noise

    def _render_targets(self, width: int, height: int, half_res: bool) -> _Targets:
        key = (width, height, half_res)
        if self._targets_key != key:
            self._targets = _Targets(width, height, half_res)
            self._targets_key = key
            self.builds["targets"] += 1
        return self._targets

    # -- the frame ----------------------------------------------------------------------------------
    def run(self, ctx, settings: dict) -> TechniqueResult:
        s = settings
        gbuf = ctx.gbuffer
        tg = self._render_targets(gbuf.width, gbuf.height, s["half_res"])
        noise = self._noise_texture(s["noise"], s["seed"])
        kernel = None
        slices, steps = horizon_layout(s["samples"]) if s["mode"] == "horizon" else (0, 0)
        if s["mode"] == "hemisphere":
            kernel = self._kernel_ubo(s["samples"], s["seed"])
        values = {
            "ao_scale": tg.scale,
            "kernel_size": s["samples"],
            "slices": slices,
            "steps": steps,
            "noise_side": s["noise"],
            "radius": s["radius"],
            "bias": s["bias"],
            "blur_side": max(s["noise"], 2),
        }

        def draw(sh, stage, sampler, texture, framebuffer, size):
            """One SSAO pass: the inputs every one reads (see _ssao_shader), then the draw."""
            sh.bind()
            sh.uniform_block("view_data", ctx.view_ubo)
            if stage == "hemisphere":
                sh.uniform_block("kernel_data", kernel)
            gpu_util.set_push_constants(sh, PUSH_CONSTANTS[stage], values)
            sh.uniform_sampler("g_position", gbuf.position)
            sh.uniform_sampler("g_normal", gbuf.normal)
            sh.uniform_sampler(sampler, texture)
            gpu_util.draw_fullscreen(sh, framebuffer, size)

        ao_size = (tg.ao_width, tg.ao_height)
        with ctx.timer.section("ssao", tg.raw_fb):
            draw(_ao_shader(s["mode"]), s["mode"], "noise_tex", noise, tg.raw_fb, ao_size)
        result = tg.raw
        if s["blur"] != "none":
            bl = _filter_shader("blur", bilateral=s["blur"] == "bilateral")
            with ctx.timer.section("ssao_blur", tg.blurred_fb):
                draw(bl, "blur", "ao_raw", tg.raw, tg.blurred_fb, ao_size)
            result = tg.blurred
        if tg.scale > 1:
            with ctx.timer.section("ssao_upsample", tg.full_fb):
                draw(_filter_shader("upsample"), "upsample", "ao_low", result, tg.full_fb, (tg.width, tg.height))
            result = tg.full

        arrays = {}
        if ctx.want_passes:
            arrays["ao_raw"] = _upsample_nearest(gpu_util.read_texture(tg.raw), tg.height, tg.width, tg.scale)
        info = {
            "mode": s["mode"],
            "samples_per_pixel": s["samples"] if s["mode"] == "hemisphere" else 2 * slices * steps,
            "kernel_limit": KERNEL_LIMIT,
            "ao_resolution": [tg.ao_width, tg.ao_height],
            "gpu_bytes": tg.bytes() + gpu_util.texture_bytes(noise),
        }
        if s["mode"] == "horizon":
            info.update(slices=slices, steps=steps)
        return TechniqueResult(ao=result, arrays=arrays, info=info)

    def free(self) -> None:
        self._kernel = self._noise = self._targets = None
        self._kernel_key = self._noise_key = self._targets_key = None
