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


def _ao_shader(mode: str) -> gpu.types.GPUShader:
    def build():
        info = gpu.types.GPUShaderCreateInfo()
        hemisphere = mode == "hemisphere"
        info.typedef_source(gpu_util.VIEW_BLOCK_GLSL + (KERNEL_BLOCK_GLSL if hemisphere else ""))
        info.uniform_buf(0, "ViewBlock", "view_data")
        if hemisphere:
            info.uniform_buf(1, "KernelBlock", "kernel_data")
        info.push_constant("IVEC4", "config")  # x: AO scale (1|2), y: kernel size | slices, z: steps, w: noise side
        info.push_constant("VEC4", "params")  # x: radius, y: bias
        info.sampler(0, "FLOAT_2D", "g_position")
        info.sampler(1, "FLOAT_2D", "g_normal")
        info.sampler(2, "FLOAT_2D", "noise_tex")
        info.vertex_in(0, "VEC2", "pos")
        info.vertex_out(gpu_util.interface("ssao_iface", ("smooth", "VEC2", "uv")))
        info.fragment_out(0, "FLOAT", "out_ao")
        info.vertex_source(gpu_util.shader_source("composite/fullscreen_vert.glsl"))
        info.fragment_source(gpu_util.shader_source("ssao/ssao_common.glsl", f"ssao/{mode}_frag.glsl"))
        return info

    return gpu_util.cached_shader(f"ssao_{mode}", build)


def _filter_shader(stage: str, bilateral: bool = False) -> gpu.types.GPUShader:
    """``stage`` 'blur' (box or bilateral variant) or 'upsample'."""
    sampler = "ao_raw" if stage == "blur" else "ao_low"

    def build():
        info = gpu.types.GPUShaderCreateInfo()
        if bilateral:
            info.define("BILATERAL")
        info.typedef_source(gpu_util.VIEW_BLOCK_GLSL)
        info.uniform_buf(0, "ViewBlock", "view_data")
        info.push_constant("IVEC4", "config")  # x: AO scale, w: blur window side (noise side)
        info.sampler(0, "FLOAT_2D", "g_position")
        info.sampler(1, "FLOAT_2D", "g_normal")
        info.sampler(2, "FLOAT_2D", sampler)
        info.vertex_in(0, "VEC2", "pos")
        info.vertex_out(gpu_util.interface("ssao_filter_iface", ("smooth", "VEC2", "uv")))
        info.fragment_out(0, "FLOAT", "out_ao")
        info.vertex_source(gpu_util.shader_source("composite/fullscreen_vert.glsl"))
        info.fragment_source(gpu_util.shader_source("ssao/ssao_common.glsl", f"ssao/{stage}_frag.glsl"))
        return info

    key = f"ssao_{stage}" + ("_bilateral" if bilateral else "")
    return gpu_util.cached_shader(key, build)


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


def _draw_fullscreen(fb, width: int, height: int, shader) -> None:
    with fb.bind():
        gpu.state.viewport_set(0, 0, width, height)
        gpu.state.depth_test_set("NONE")
        gpu.state.blend_set("NONE")
        gpu_util.fullscreen_batch(shader).draw(shader)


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


def _is_int(x) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool)


class SSAO(Technique):
    """Screen-space ambient occlusion (``--technique ssao``)."""

    name = "ssao"
    kind = "ao"
    defaults = {
        "mode": "hemisphere",
        "samples": 64,
        "radius": 0.5,
        "bias": 0.025,
        "noise": 4,
        "blur": "bilateral",
        "half_res": False,
        "seed": 0,
    }
    cli_names = {
        "ao_mode": "mode",
        "ao_samples": "samples",
        "ao_radius": "radius",
        "ao_bias": "bias",
        "ao_noise": "noise",
        "ao_blur": "blur",
        "ao_half_res": "half_res",
    }

    def __init__(self, renderer):
        super().__init__(renderer)
        self.builds: Counter = Counter()
        self._kernel_key = self._kernel = None
        self._noise_key = self._noise = None
        self._targets_key = self._targets = None

    # -- settings -------------------------------------------------------------------------------
    @classmethod
    def add_arguments(cls, parser) -> None:
        g = parser.add_argument_group("ssao")
        g.add_argument("--ao-mode", choices=MODES, help="hemisphere kernel (the original) or horizon-based (GTAO)")
        g.add_argument(
            "--ao-samples", type=int, metavar="N", help=f"samples (depth taps) per pixel, 1..{KERNEL_LIMIT} (64)"
        )
        g.add_argument("--ao-radius", type=float, metavar="R", help="occlusion radius in world units (0.5)")
        g.add_argument("--ao-bias", type=float, metavar="X", help="depth bias against self-occlusion (0.025)")
        g.add_argument("--ao-noise", type=int, metavar="N", help=f"rotation-noise texture side, 1..{NOISE_LIMIT} (4)")
        g.add_argument("--ao-blur", choices=BLURS, help="blur after the AO pass (bilateral)")
        g.add_argument(
            "--ao-half-res", action="store_true", default=None, help="compute AO at half resolution, then upsample"
        )

    @classmethod
    def validate(cls, settings: dict) -> dict:
        s = dict(settings)
        if s["mode"] not in MODES:
            raise ValueError(f"ssao: mode must be one of {', '.join(MODES)}, got {s['mode']!r}")
        if s["blur"] not in BLURS:
            raise ValueError(f"ssao: blur must be one of {', '.join(BLURS)}, got {s['blur']!r}")
        if not _is_int(s["samples"]) or not 1 <= s["samples"] <= KERNEL_LIMIT:
            raise ValueError(
                f"ssao: kernel size (samples) must be an integer in 1..{KERNEL_LIMIT}, got {s['samples']!r}"
            )
        if s["mode"] == "horizon" and s["samples"] < 2:
            raise ValueError("ssao: horizon mode needs at least 2 samples (one step to each side)")
        if not _is_int(s["noise"]) or not 1 <= s["noise"] <= NOISE_LIMIT:
            raise ValueError(f"ssao: noise texture side must be an integer in 1..{NOISE_LIMIT}, got {s['noise']!r}")
        try:
            radius, bias = float(s["radius"]), float(s["bias"])
        except (TypeError, ValueError):
            raise ValueError(f"ssao: radius and bias must be numbers, got {s['radius']!r}, {s['bias']!r}") from None
        if not math.isfinite(radius) or radius <= 0.0:
            raise ValueError(f"ssao: radius must be a positive number of world units, got {s['radius']!r}")
        if not math.isfinite(bias) or not 0.0 <= bias < radius:
            raise ValueError(f"ssao: bias must be in [0, radius={radius:g}), got {s['bias']!r}")
        if not isinstance(s["half_res"], (bool, np.bool_)) and s["half_res"] not in (0, 1):
            raise ValueError(f"ssao: half_res must be true or false, got {s['half_res']!r}")
        if not _is_int(s["seed"]):
            raise ValueError(f"ssao: seed must be an integer, got {s['seed']!r}")
        s.update(radius=radius, bias=bias, half_res=bool(s["half_res"]), samples=int(s["samples"]))
        s.update(noise=int(s["noise"]), seed=int(s["seed"]))
        return s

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
        if s["mode"] == "horizon":
            slices, steps = horizon_layout(s["samples"])
            config = (tg.scale, slices, steps, s["noise"])
        else:
            config = (tg.scale, s["samples"], 0, s["noise"])
            kernel = self._kernel_ubo(s["samples"], s["seed"])

        sh = _ao_shader(s["mode"])
        with ctx.timer.section("ssao", tg.raw_fb):
            sh.bind()
            sh.uniform_block("view_data", ctx.view_ubo)
            if kernel is not None:
                sh.uniform_block("kernel_data", kernel)
            sh.uniform_int("config", config)
            sh.uniform_float("params", (s["radius"], s["bias"], 0.0, 0.0))
            sh.uniform_sampler("g_position", gbuf.position)
            sh.uniform_sampler("g_normal", gbuf.normal)
            sh.uniform_sampler("noise_tex", noise)
            _draw_fullscreen(tg.raw_fb, tg.ao_width, tg.ao_height, sh)

        result = tg.raw
        if s["blur"] != "none":
            bl = _filter_shader("blur", bilateral=s["blur"] == "bilateral")
            with ctx.timer.section("ssao_blur", tg.blurred_fb):
                bl.bind()
                bl.uniform_block("view_data", ctx.view_ubo)
                bl.uniform_int("config", (tg.scale, 0, 0, max(s["noise"], 2)))
                bl.uniform_sampler("g_position", gbuf.position)
                bl.uniform_sampler("g_normal", gbuf.normal)
                bl.uniform_sampler("ao_raw", tg.raw)
                _draw_fullscreen(tg.blurred_fb, tg.ao_width, tg.ao_height, bl)
            result = tg.blurred
        if tg.scale > 1:
            up = _filter_shader("upsample")
            with ctx.timer.section("ssao_upsample", tg.full_fb):
                up.bind()
                up.uniform_block("view_data", ctx.view_ubo)
                up.uniform_int("config", (tg.scale, 0, 0, 0))
                up.uniform_sampler("g_position", gbuf.position)
                up.uniform_sampler("g_normal", gbuf.normal)
                up.uniform_sampler("ao_low", result)
                _draw_fullscreen(tg.full_fb, tg.width, tg.height, up)
            result = tg.full

        arrays = {}
        if ctx.want_passes:
            arrays["ao_raw"] = _upsample_nearest(gpu_util.read_texture(tg.raw), tg.height, tg.width, tg.scale)
        info = {
            "mode": s["mode"],
            "samples_per_pixel": s["samples"] if s["mode"] == "hemisphere" else 2 * config[1] * config[2],
            "kernel_limit": KERNEL_LIMIT,
            "ao_resolution": [tg.ao_width, tg.ao_height],
            "gpu_bytes": tg.bytes() + gpu_util.texture_bytes(noise),
        }
        if s["mode"] == "horizon":
            info.update(slices=config[1], steps=config[2])
        return TechniqueResult(ao=result, arrays=arrays, info=info)

    def free(self) -> None:
        self._kernel = self._noise = self._targets = None
        self._kernel_key = self._noise_key = self._targets_key = None
