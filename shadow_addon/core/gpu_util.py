"""Small helpers around Blender's ``gpu`` module shared by every pass.

- reading textures back into numpy correctly (``Buffer`` exposes Fortran strides in 5.0.1),
- loading GLSL stage sources from ``gpu_shaders/`` and caching compiled shaders,
- packing matrices and light lists into std140 uniform buffers,
- a full-screen triangle batch and a GPU sync for timings.
"""

from __future__ import annotations

import os
import time
from contextlib import contextmanager

import gpu
import numpy as np

SHADER_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "gpu_shaders")

MAX_LIGHTS = 32
"""Lights in one frame; the light uniform block is sized for this many (std140, 64 bytes each)."""

LIGHT_TYPE_CODE = {"sun": 0.0, "point": 1.0, "spot": 2.0}

_SHADERS: dict[str, gpu.types.GPUShader] = {}


# -- reading back -------------------------------------------------------------------------------


def buffer_to_numpy(buf) -> np.ndarray:
    """A ``gpu.types.Buffer`` as a C-ordered numpy array of its ``dimensions``.

    ``numpy.asarray(buf)`` exposes reversed strides in Blender 5.0.1, which scrambles
    multi-dimensional reads; the underlying memory is C-ordered, so re-read it flat.
    """
    dims = tuple(buf.dimensions) if isinstance(buf.dimensions, (list, tuple)) else (buf.dimensions,)
    return np.asarray(buf).ravel(order="F").reshape(dims).copy()


def read_texture(tex, flip: bool = True) -> np.ndarray:
    """Read a 2D texture into ``(H, W[, C])`` float32 numpy, row 0 at the top when ``flip``."""
    a = buffer_to_numpy(tex.read()).astype(np.float32, copy=False)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    return a[::-1].copy() if flip else a


def read_framebuffer_layer(fb, width: int, height: int, channels: int = 1, slot: int = 0) -> np.ndarray:
    """Read a framebuffer's colour slot as float32 ``(H, W[, C])``, row 0 at the top."""
    with fb.bind():
        buf = fb.read_color(0, 0, width, height, channels, slot, "FLOAT")
    a = buffer_to_numpy(buf).reshape(height, width, channels)
    if channels == 1:
        a = a[..., 0]
    return a[::-1].copy()


def sync(fb) -> None:
    """Wait for the GPU: reading one pixel back forces the queued work to finish."""
    with fb.bind():
        fb.read_color(0, 0, 1, 1, 4, 0, "FLOAT")


class Timer:
    """Per-pass wall-clock timings in milliseconds, each read after a GPU sync."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self.times: dict[str, float] = {}

    @contextmanager
    def section(self, name: str, fb=None):
        start = time.perf_counter()
        try:
            yield
        finally:
            if self.enabled and fb is not None:
                sync(fb)
            self.times[name] = self.times.get(name, 0.0) + (time.perf_counter() - start) * 1000.0


# -- shaders ------------------------------------------------------------------------------------


def shader_source(*relpaths: str) -> str:
    """Concatenate GLSL files from ``gpu_shaders/`` (shared snippets first, then the stage)."""
    parts = []
    for rel in relpaths:
        with open(os.path.join(SHADER_DIR, rel), encoding="utf-8") as fh:
            parts.append(f"/* ---- {rel} ---- */\n" + fh.read())
    return "\n".join(parts)


def cached_shader(key: str, build) -> gpu.types.GPUShader:
    """Compile once per process: ``build()`` returns a ``GPUShaderCreateInfo``."""
    shader = _SHADERS.get(key)
    if shader is None:
        shader = gpu.shader.create_from_info(build())
        _SHADERS[key] = shader
    return shader


def interface(name: str, *varyings: tuple[str, str, str]) -> gpu.types.GPUStageInterfaceInfo:
    """A stage interface from ``(qualifier, type, name)`` triples (qualifier: smooth/flat/no_perspective)."""
    iface = gpu.types.GPUStageInterfaceInfo(name)
    for qualifier, typ, var in varyings:
        getattr(iface, qualifier)(typ, var)
    return iface


# -- uniform buffers ----------------------------------------------------------------------------

VIEW_BLOCK_GLSL = """
struct ViewBlock {
  mat4 view_proj;      /* world -> clip */
  mat4 view;           /* world -> view */
  mat4 inv_view_proj;  /* clip -> world */
  mat4 proj;           /* view -> clip */
  vec4 camera_pos;     /* xyz world position, w = 1 perspective / 0 orthographic */
  vec4 size;           /* width, height, 1/width, 1/height */
};
"""

LIGHT_BLOCK_GLSL = f"""
#define MAX_LIGHTS {MAX_LIGHTS}
struct LightData {{
  vec4 position;   /* xyz world position, w = type: 0 sun, 1 point, 2 spot */
  vec4 direction;  /* xyz unit direction the light shines along, w = cos(outer half angle) */
  vec4 color;      /* rgb = colour * energy, w = cos(inner half angle) */
  vec4 params;     /* x = radius (soft shadows), yzw reserved */
}};
struct LightBlock {{
  LightData lights[MAX_LIGHTS];
  vec4 ambient;    /* rgb ambient irradiance */
  ivec4 count;     /* x = number of lights */
}};
"""


def mat_std140(m: np.ndarray) -> np.ndarray:
    """A row-major numpy 4x4 as GLSL's column-major float32 layout."""
    return np.asarray(m, dtype=np.float32).T.reshape(-1)


def view_block(view) -> gpu.types.GPUUniformBuf:
    vp = view.view_proj
    data = np.concatenate(
        [
            mat_std140(vp),
            mat_std140(view.view_matrix),
            mat_std140(np.linalg.inv(vp)),
            mat_std140(view.proj_matrix),
            np.array([*view.position, 1.0 if view.is_perspective else 0.0], np.float32),
            np.array([view.width, view.height, 1.0 / view.width, 1.0 / view.height], np.float32),
        ]
    ).astype(np.float32)
    return gpu.types.GPUUniformBuf(data.tobytes())


def light_block(lights, ambient) -> gpu.types.GPUUniformBuf:
    if len(lights) > MAX_LIGHTS:
        raise ValueError(f"{len(lights)} lights: at most {MAX_LIGHTS} lights per frame are supported")
    data = np.zeros((MAX_LIGHTS, 4, 4), np.float32)
    for i, light in enumerate(lights):
        data[i, 0, :3] = light.position
        data[i, 0, 3] = LIGHT_TYPE_CODE[light.type]
        data[i, 1, :3] = light.direction
        data[i, 1, 3] = light.cos_outer
        data[i, 2, :3] = light.color * light.energy
        data[i, 2, 3] = light.cos_inner
        data[i, 3, 0] = light.radius
    tail = np.zeros(8, np.float32)
    tail[:3] = ambient
    counts = np.array([len(lights), 0, 0, 0], np.int32)
    raw = data.tobytes() + tail[:4].tobytes() + counts.tobytes()
    return gpu.types.GPUUniformBuf(raw)


# -- geometry -----------------------------------------------------------------------------------

_FULLSCREEN: dict[int, gpu.types.GPUBatch] = {}


def fullscreen_batch(shader) -> gpu.types.GPUBatch:
    """One triangle covering the screen; attribute ``pos`` (VEC2) in clip space."""
    key = id(shader)
    batch = _FULLSCREEN.get(key)
    if batch is None:
        from gpu_extras.batch import batch_for_shader

        batch = batch_for_shader(shader, "TRIS", {"pos": [(-1.0, -1.0), (3.0, -1.0), (-1.0, 3.0)]})
        _FULLSCREEN[key] = batch
    return batch


def texture_bytes(tex, layers: int = 1) -> int:
    """Approximate GPU bytes of a texture (for memory reports)."""
    bpp = {
        "RGBA32F": 16,
        "RGBA16F": 8,
        "R32F": 4,
        "R16F": 2,
        "R32I": 4,
        "R32UI": 4,
        "DEPTH_COMPONENT32F": 4,
        "RG16F": 4,
        "RG32F": 8,
        "RGBA8": 4,
    }.get(tex.format, 4)
    return tex.width * tex.height * bpp * layers


# -- allocation ---------------------------------------------------------------------------------

FORMAT_BYTES = {
    "RGBA32F": 16,
    "RGBA16F": 8,
    "RG32F": 8,
    "RG16F": 4,
    "RGBA8": 4,
    "R32F": 4,
    "R32I": 4,
    "R32UI": 4,
    "R16F": 2,
    "DEPTH_COMPONENT32F": 4,
}


class GPUResourceError(ValueError):
    """The GPU cannot hold a texture the frame needs; ``str()`` is one line naming what and how big."""


def memory_text(nbytes: float) -> str:
    """Bytes as people read them: ``3.2 GB``, ``48 MB``."""
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= scale:
            return f"{nbytes / scale:.1f} {unit}"
    return f"{int(nbytes)} bytes"


def new_texture(size, what: str, *, layers: int = 0, format: str = "RGBA8", data=None):
    """``gpu.types.GPUTexture(size, layers=..., format=..., data=...)``, or a :class:`GPUResourceError`.

    ``what`` names the texture for the message (``"G-buffer position"``).  Sizes beyond the
    GPU's limits are refused before asking; an allocation the driver refuses (llvmpipe refuses
    textures above 1 GiB) becomes the same one-line error instead of ``RuntimeError``.
    """
    w, h = int(size[0]), int(size[1])
    shape = f"{w}x{h}" + (f"x{layers} layers" if layers else "")
    nbytes = w * h * max(int(layers), 1) * FORMAT_BYTES.get(format, 4)
    limit = int(gpu.capabilities.max_texture_size_get())
    if not (1 <= w <= limit and 1 <= h <= limit):
        raise GPUResourceError(f"{shape} for the {what}: the GPU's textures are at most {limit}x{limit}")
    if layers:
        max_layers = int(gpu.capabilities.max_texture_layers_get())
        if layers > max_layers:
            raise GPUResourceError(f"{shape} for the {what}: the GPU's texture arrays have at most {max_layers} layers")
    kwargs = {"format": format}
    if layers:
        kwargs["layers"] = int(layers)
    if data is not None:
        kwargs["data"] = data
    try:
        return gpu.types.GPUTexture((w, h), **kwargs)
    except (RuntimeError, MemoryError, OverflowError) as exc:
        raise GPUResourceError(
            f"{shape} {format} needs {memory_text(nbytes)} of GPU memory for the {what}; the GPU refused it"
        ) from exc
