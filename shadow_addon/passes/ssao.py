"""Screen-space ambient occlusion: the original's hemisphere kernel and a horizon-based mode.

Reads the frame's G-buffer (hardware depth and world normal; view space through the view
UBO) and returns an AO texture (1 = open) that the composite multiplies into every
light and the ambient term.  Passes, each timed:

``ssao``          raw AO at the AO resolution: ``hemisphere`` (the original's normal-
                  oriented kernel with range check, :data:`KERNEL_LIMIT` samples at most,
                  kept in a uniform buffer) or ``horizon`` (GTAO slices with an analytic
                  cosine-weighted integral); optionally interleaved (each pixel of a 2x2
                  block takes a quarter of the samples); it also writes the packed texel
                  (ao, view distance, octahedral normal) every later pass reads;
``ssao_blur``     ``box`` (the original's 4x4 average over one noise tile) or
                  ``bilateral`` (the same window, weighted by tangent-plane distance and
                  normal similarity: no halos across silhouettes), each as two 1-D passes;
                  ``bilateral-2d`` in one 2-D pass; ``none`` skips it;
``ssao_upsample`` at half resolution (the default): joint bilateral upsampling to full size.

Half resolution renders AO for every second G-buffer texel in x and y (the full-size
G-buffer is read directly, so nothing is downsampled) and upsamples edge-aware.

What is cached on the technique and rebuilt only when its inputs change: the sample
kernel UBO (``samples``, ``seed``), the rotation-noise texture (``noise``, ``seed``),
the AO render targets (frame size, ``half_res``).  ``builds`` counts each rebuild.
Radius, bias, mode, blur and interleaving are push constants or shader variants:
changing them rebuilds nothing.
"""

from __future__ import annotations

import math
from collections import Counter

import bpy  # noqa: F401  (Blender first: gpu and mathutils exist only once it is loaded)
import gpu
import numpy as np

from ..core import gpu_util
from ..core.settings import Setting
from ..core.shader_iface import Field, PushConstants, Struct, Uniform, setting_uniforms
from .technique import Technique, TechniqueResult

KERNEL_LIMIT = 256
"""Most hemisphere samples per pixel (the kernel UBO holds this many vec4: 4 KiB, std140).

It also bounds the horizon mode's depth taps per pixel (slices x steps x 2)."""

NOISE_LIMIT = 64
"""Largest side of the tiled rotation-noise texture."""

MODES = ("hemisphere", "horizon")
BLURS = ("none", "box", "bilateral", "bilateral-2d")
INTERLEAVE = ("auto", "on", "off")

KERNEL_BLOCK = Struct(
    "KernelBlock",
    [
        Field(
            "vec4",
            "samples",
            "xyz: hemisphere sample in the tangent frame (z along the normal), w unused",
            count=KERNEL_LIMIT,
            count_name="KERNEL_LIMIT",
        )
    ],
    defines={"KERNEL_LIMIT": KERNEL_LIMIT},
)
"""The hemisphere kernel, uploaded once per (samples, seed)."""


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


def interleaved(settings: dict) -> bool:
    """Whether a frame with these (resolved) settings samples interleaved: ``on``, or ``auto`` in horizon mode."""
    mode = settings["interleave"]
    return mode == "on" or (mode == "auto" and settings["mode"] == "horizon")


def blur_side(noise: int, interleave: bool) -> int:
    """Side of the blur window, AO pixels: one noise tile (at least 2), even when interleaved so that
    the window holds whole 2x2 blocks (every quarter of the samples alike)."""
    side = max(noise, 2)
    return side + (side % 2) if interleave else side


# -- shaders ----------------------------------------------------------------------------------------


def _ssao_shader(key: str, stage: str, samplers, outputs, *, push_constants, defines=None, kernel=False):
    """One SSAO pass: ``ssao_common.glsl`` + ``ssao/<stage>_frag.glsl``, the view block and the
    named ``(type, name)`` samplers and outputs; ``kernel`` adds the hemisphere block."""
    return gpu_util.fullscreen_shader(
        key,
        ["ssao/ssao_common.glsl", f"ssao/{stage}_frag.glsl"],
        defines=defines,
        typedefs=[gpu_util.VIEW_BLOCK_GLSL, KERNEL_BLOCK.glsl() if kernel else ""],
        uniform_bufs=[("ViewBlock", "view_data")] + ([("KernelBlock", "kernel_data")] if kernel else []),
        push_constants=push_constants,
        samplers=[("FLOAT_2D", name) for name in samplers],
        outputs=outputs,
    )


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
        glsl="INT",
        uniform="kernel_size",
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
        glsl="FLOAT",
        trades="Larger radius: wider, darker occlusion, more cache misses and haloing",
    ),
    Setting(
        "bias",
        0.025,
        "depth bias against self-occlusion, below the radius",
        min=0.0,
        flag="--ao-bias",
        metavar="X",
        glsl="FLOAT",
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
        glsl="INT",
        uniform="noise_side",
        trades="Larger noise tile: less banding, needs a wider blur",
    ),
    Setting(
        "blur",
        "bilateral",
        "blur after the AO pass (box, bilateral: two 1-D passes; bilateral-2d: one 2-D pass)",
        choices=BLURS,
        flag="--ao-blur",
        trades="Bilateral keeps silhouettes sharp; box is cheaper but bleeds across edges; "
        "bilateral-2d weighs every tap against the centre (the separable form approximates that "
        "at edges) at n^2 instead of 2n taps for an n x n noise tile",
    ),
    Setting(
        "half_res",
        True,
        "compute AO at half resolution, then upsample edge-aware (the flag: at full resolution)",
        flag="--ao-full-res",
        trades="Half resolution: about 4x fewer AO pixels, a little error at edges; full resolution costs "
        "about twice the frame",
    ),
    Setting(
        "interleave",
        "auto",
        "interleaved sampling, each pixel of a 2x2 block taking a quarter of the samples (auto: in horizon mode only)",
        choices=INTERLEAVE,
        flag="--ao-interleave",
        trades="Interleaved: a quarter of the AO pass's work, the blur recombines the block; a little more "
        "noise (hemisphere mode's 64 random directions lose most: off there by default)",
    ),
    Setting("seed", 0, "random seed of the kernel and noise", trades="Same seed, same image"),
)
"""SSAO's settings (``SSAO.SETTINGS``); those that reach a shader name their push constant."""

_AS_SETTINGS = setting_uniforms(SETTINGS)
"""Push constants that carry a setting (declared in its row): kernel_size (hemisphere samples per
block of pixels: entries of kernel_data used), radius (occlusion radius, world units), bias (a sample
is occluded by a surface this much nearer the camera, world units), noise_side (side of the tiled
rotation-noise texture, AO pixels)."""
_AO_SCALE = Uniform("INT", "ao_scale", "G-buffer texels per AO pixel along x and y: 1 full resolution, 2 half")
_INTERLEAVE = Uniform("INT", "interleave", "1: each pixel of a 2x2 block takes a quarter of the samples")
_BLUR_SIDE = Uniform("INT", "blur_side", "side of the square blur window, AO pixels (one noise tile)")
_BLUR_AXIS = Uniform("INT", "blur_axis", "the separable pass's direction: 0 along x, 1 along y")
_SLICES = Uniform("INT", "slices", "slice planes through the view vector per pixel")
_STEPS = Uniform("INT", "steps", "depth samples per slice and side (see horizon_layout)")

PUSH_CONSTANTS = {
    "hemisphere": PushConstants(
        _AO_SCALE,
        _AS_SETTINGS["samples"],
        _INTERLEAVE,
        _AS_SETTINGS["noise"],
        _AS_SETTINGS["radius"],
        _AS_SETTINGS["bias"],
    ),
    "horizon": PushConstants(_AO_SCALE, _SLICES, _STEPS, _INTERLEAVE, _AS_SETTINGS["noise"], _AS_SETTINGS["radius"]),
    "blur": PushConstants(_AO_SCALE, _BLUR_SIDE, _BLUR_AXIS),
    "blur_box": PushConstants(_BLUR_SIDE, _BLUR_AXIS),  # the box weighs no surfaces: no ao_scale
    "blur_2d": PushConstants(_AO_SCALE, _BLUR_SIDE),
    "upsample": PushConstants(_AO_SCALE),
}
"""The settings each SSAO shader reads, one push constant each, by mode or filter stage;
:meth:`SSAO.run` fills every shader's from the resolved settings and what the frame computes."""

_AO_OUTPUTS = [("FLOAT", "out_ao"), ("VEC4", "out_packed")]
"""The AO pass writes the raw AO and the packed ``(ao, distance, oct normal)`` texel (ssao_common)."""


def _ao_shader(mode: str) -> gpu.types.GPUShader:
    return _ssao_shader(
        f"ssao_{mode}",
        mode,
        ("g_depth", "g_normal", "noise_tex"),
        _AO_OUTPUTS,
        kernel=mode == "hemisphere",
        push_constants=PUSH_CONSTANTS[mode],
    )


def _blur_shader(blur: str, packed_out: bool) -> gpu.types.GPUShader:
    """The blur ``blur`` (box, bilateral: one separable pass, run along x then y; bilateral-2d: one
    2-D pass) writing the packed texel (``packed_out``, for the next pass) or the AO alone."""
    defines = {}
    if blur.startswith("bilateral"):
        defines["BILATERAL"] = None
    if blur == "bilateral-2d":
        defines["BLUR_2D"] = None
    if packed_out:
        defines["OUT_PACKED"] = None
    return _ssao_shader(
        f"ssao_blur_{blur}" + ("_packed" if packed_out else ""),
        "blur",
        ("ao_in",),
        [("VEC4", "out_packed")] if packed_out else [("FLOAT", "out_ao")],
        defines=defines,
        push_constants=PUSH_CONSTANTS[_blur_stage(blur)],
    )


def _blur_stage(blur: str) -> str:
    """The PUSH_CONSTANTS entry of blur ``blur``."""
    return {"box": "blur_box", "bilateral": "blur", "bilateral-2d": "blur_2d"}[blur]


def _upsample_shader() -> gpu.types.GPUShader:
    return _ssao_shader(
        "ssao_upsample",
        "upsample",
        ("g_depth", "g_normal", "ao_low"),
        [("FLOAT", "out_ao")],
        push_constants=PUSH_CONSTANTS["upsample"],
    )


# -- render targets -----------------------------------------------------------------------------------


class _Targets:
    """AO textures of one frame size.

    At the AO resolution: ``raw`` (R16F) and ``packed`` (RGBA32F: ao, distance, oct normal),
    both written by the AO pass; ``packed_x``, the separable blur's first pass; ``blurred``, the
    blur's result (R16F at full resolution, where it is the output; packed at half, where the
    upsampling reads it).  At half resolution also ``full`` (R16F), the upsampled output.
    """

    def __init__(self, width: int, height: int, half_res: bool):
        self.scale = 2 if half_res else 1
        self.width, self.height = width, height
        self.ao_width, self.ao_height = -(-width // self.scale), -(-height // self.scale)
        size = (self.ao_width, self.ao_height)
        self.raw = gpu_util.new_texture(size, "SSAO raw", format="R16F")
        self.packed = gpu_util.new_texture(size, "SSAO packed", format="RGBA32F")
        self.packed_x = gpu_util.new_texture(size, "SSAO blur pass 1", format="RGBA32F")
        self.blurred = gpu_util.new_texture(size, "SSAO blurred", format="RGBA32F" if half_res else "R16F")
        self.raw_fb = gpu.types.GPUFrameBuffer(color_slots=(self.raw, self.packed))
        self.packed_x_fb = gpu.types.GPUFrameBuffer(color_slots=(self.packed_x,))
        self.blurred_fb = gpu.types.GPUFrameBuffer(color_slots=(self.blurred,))
        self.full = self.full_fb = None
        if half_res:
            self.full = gpu_util.new_texture((width, height), "SSAO full size", format="R16F")
            self.full_fb = gpu.types.GPUFrameBuffer(color_slots=(self.full,))

    def bytes(self) -> int:
        textures = [t for t in (self.raw, self.packed, self.packed_x, self.blurred, self.full) if t is not None]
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


_PARITY_RAY = np.array([0.5773503, 0.5773491, 0.5773515])  # no axis, no diagonal: edges are rarely hit exactly


def camera_inside(scene, eye: np.ndarray) -> str | None:
    """The name of a closed mesh of ``scene`` that contains the point ``eye``, or None.

    Screen-space AO is meaningless there (every sample is occluded by the inside of the surface
    around the camera), so the technique warns.  The test is ray parity in numpy: a ray from the
    eye (in the object's own coordinates) crossing a closed surface an odd number of times starts
    inside it.  Only closed meshes (every edge on two faces) whose bounding box holds the eye are
    tested, so a camera outside every box, the usual case, costs one box test per object."""
    from ..core.instances import placed_around

    for obj in [p for o in scene.objects for p in placed_around(o, eye)]:  # instanced: those around the eye
        mesh = obj.mesh
        if len(mesh.triangles) == 0:
            continue
        try:
            local = np.linalg.solve(obj.matrix, np.append(np.asarray(eye, np.float64), 1.0))
        except np.linalg.LinAlgError:
            continue
        p = local[:3] / local[3]
        lo, hi = mesh.bounds
        if not (np.all(p >= lo) and np.all(p <= hi)) or not mesh.report.closed:
            continue
        tri = mesh.positions[mesh.triangles]
        e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        h = np.cross(_PARITY_RAY, e2)
        det = np.einsum("ij,ij->i", e1, h)
        ok = np.abs(det) > 1e-12 * np.abs(det).max() if len(det) else det > 0
        inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
        sv = p - tri[:, 0]
        u = np.einsum("ij,ij->i", sv, h) * inv
        q = np.cross(sv, e1)
        v = (q @ _PARITY_RAY) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
        hits = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        if np.count_nonzero(hits) % 2 == 1:
            return obj.name or mesh.name
    return None


class SSAO(Technique):
    """Screen-space ambient occlusion (``--technique ssao``)."""

    name = "ssao"
    kind = "ao"
    label = "SSAO"
    description = "Screen-space ambient occlusion: contact darkening, no light shadows"
    SETTINGS = SETTINGS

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
            data = KERNEL_BLOCK.zeros()
            data["samples"][:samples, :3] = hemisphere_kernel(samples, seed)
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
        interleave = interleaved(s)
        slices, steps = horizon_layout(s["samples"]) if s["mode"] == "horizon" else (0, 0)
        pixel_slices = -(-slices // 4) if interleave else slices  # a block shares 4 x pixel_slices
        if s["mode"] == "hemisphere":
            kernel = self._kernel_ubo(s["samples"], s["seed"])
        computed = {  # what the frame decides; settings fill the rest (PushConstants.values)
            "ao_scale": tg.scale,
            "interleave": int(interleave),
            "slices": pixel_slices,
            "steps": steps,
            "blur_side": blur_side(s["noise"], interleave),
            "blur_axis": 0,
        }

        def draw(sh, stage, textures, framebuffer, size):
            """One SSAO pass: the view block (and kernel), its push constants and textures, then the draw."""
            sh.bind()
            sh.uniform_block("view_data", ctx.view_ubo)
            if stage == "hemisphere":
                sh.uniform_block("kernel_data", kernel)
            gpu_util.set_push_constants(sh, PUSH_CONSTANTS[stage], PUSH_CONSTANTS[stage].values(s, **computed))
            for name, texture in textures.items():
                sh.uniform_sampler(name, texture)
            gpu_util.draw_fullscreen(sh, framebuffer, size)

        ao_size = (tg.ao_width, tg.ao_height)
        half = tg.scale > 1
        with ctx.timer.section("ssao", tg.raw_fb):
            inputs = {"g_depth": gbuf.depth, "g_normal": gbuf.normal, "noise_tex": noise}
            draw(_ao_shader(s["mode"]), s["mode"], inputs, tg.raw_fb, ao_size)
        result, packed = tg.raw, tg.packed
        if s["blur"] != "none":
            with ctx.timer.section("ssao_blur", tg.blurred_fb):
                stage = _blur_stage(s["blur"])
                if s["blur"] == "bilateral-2d":
                    draw(_blur_shader(s["blur"], half), stage, {"ao_in": tg.packed}, tg.blurred_fb, ao_size)
                else:  # separable: along x into packed_x, then along y
                    draw(_blur_shader(s["blur"], True), stage, {"ao_in": tg.packed}, tg.packed_x_fb, ao_size)
                    computed["blur_axis"] = 1
                    draw(_blur_shader(s["blur"], half), stage, {"ao_in": tg.packed_x}, tg.blurred_fb, ao_size)
            result = packed = tg.blurred
        if half:
            with ctx.timer.section("ssao_upsample", tg.full_fb):
                inputs = {"g_depth": gbuf.depth, "g_normal": gbuf.normal, "ao_low": packed}
                draw(_upsample_shader(), "upsample", inputs, tg.full_fb, (tg.width, tg.height))
            result = tg.full

        arrays = {}
        if ctx.want_passes:
            arrays["ao_raw"] = _upsample_nearest(gpu_util.read_texture(tg.raw), tg.height, tg.width, tg.scale)
        if s["mode"] == "hemisphere":
            block = s["samples"]
            per_pixel = -(-block // 4) if interleave and block >= 4 else block
        else:
            per_pixel = 2 * pixel_slices * steps
            block = 4 * per_pixel if interleave else per_pixel
        info = {
            "mode": s["mode"],
            "samples_per_pixel": per_pixel,
            "samples_per_block": block,
            "interleave": interleave,
            "kernel_limit": KERNEL_LIMIT,
            "ao_resolution": [tg.ao_width, tg.ao_height],
            "gpu_bytes": tg.bytes() + gpu_util.texture_bytes(noise),
        }
        if s["mode"] == "horizon":
            info.update(slices=slices if not interleave else 4 * pixel_slices, steps=steps)
        inside = camera_inside(ctx.scene, ctx.view.position)
        if inside is not None:
            info["warnings"] = [
                f"ssao: the camera is inside the closed mesh '{inside}': screen-space AO there is meaningless"
            ]
        return TechniqueResult(ao=result, arrays=arrays, info=info)

    def free(self) -> None:
        self._kernel = self._noise = self._targets = None
        self._kernel_key = self._noise_key = self._targets_key = None
