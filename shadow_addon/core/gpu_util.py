"""Small helpers around Blender's ``gpu`` module shared by every pass.

- reading textures back into numpy correctly (``Buffer`` exposes Fortran strides in 5.0.1),
- loading GLSL stage sources from ``gpu_shaders/`` and caching compiled shaders,
- packing matrices and light lists into std140 uniform buffers, and a buffer kept across frames
  (:class:`KeptUniformBuf`),
- the full-screen pass: one shader builder (:func:`fullscreen_shader`) and one draw
  (:func:`draw_fullscreen`) for every pass that shades each pixel of a target once,
- a GPU sync for timings, and the draw state a pass sets and puts back (:func:`draw_state`),
- one registry of the GPU objects cached at module level (:func:`register_cache`, :func:`free_all`).
"""

from __future__ import annotations

import atexit
import os
import time
from collections.abc import Mapping, Sequence
from contextlib import contextmanager

import bpy  # noqa: F401  (Blender first: gpu and mathutils exist only once it is loaded)
import gpu
import numpy as np

from .shader_iface import Field, Struct

SHADER_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "gpu_shaders")

MAX_LIGHTS = 32
"""Lights in one frame; the light uniform block is sized for this many (std140, 64 bytes each)."""

LIGHT_TYPE_CODE = {"sun": 0.0, "point": 1.0, "spot": 2.0, "area": 3.0}

AREA_CODE = {"point": 0.0, "rect": 1.0, "disk": 2.0}
"""How the composite integrates an area light: ``rect`` (square, rectangle) and ``disk`` (disk,
ellipse: a polygon of :data:`AREA_DISK_SIDES`) exactly over the emitter, ``point`` for one of no area."""
AREA_DISK_SIDES = 32
"""Sides of the polygon a disk or ellipse emitter is integrated as (its area matched: see
:func:`area_emitter`); 32 sides put the irradiance within 0.1 % of the round shape's."""


def area_emitter(light) -> tuple[np.ndarray, np.ndarray, float, float]:
    """An area light's ``(half_x, half_y, code, 1 / area)`` for the composite: the half-extent
    vectors of its shape (world), its :data:`AREA_CODE` and one over its emitter's area.

    A disk or ellipse is integrated as a polygon of :data:`AREA_DISK_SIDES` vertices on the
    ellipse scaled to the ellipse's area, so the emitted power is the light's.  ``energy`` is
    the light's radiant intensity normal to it (emitter area x radiance): the composite takes
    colour x energy / area as its radiance, which the polygon's exact irradiance integral multiplies."""
    from .lightshape import frame

    w, h = light.size
    t, b = frame(np.asarray(light.direction, np.float64), light.tangent)
    if light.shape in ("DISK", "ELLIPSE"):
        n = AREA_DISK_SIDES
        scale = np.sqrt(np.pi / (0.5 * n * np.sin(2 * np.pi / n)))  # polygon area = ellipse area
        half_x, half_y, code = t * (w / 2) * scale, b * (h / 2) * scale, AREA_CODE["disk"]
        area = np.pi * w * h / 4
    else:
        half_x, half_y, code = t * (w / 2), b * (h / 2), AREA_CODE["rect"]
        area = w * h
    if area <= 1e-12 * max(1.0, float(np.dot(light.position, light.position))):
        return np.zeros(3), np.zeros(3), AREA_CODE["point"], 0.0
    return half_x, half_y, code, 1.0 / area


_SHADERS: dict[str, gpu.types.GPUShader] = {}

# -- lifetime: every GPU object cached at module level, freed in one call -----------------------

_CACHES: dict[str, object] = {}
"""name -> a container of GPU objects (anything with ``clear()`` and ``len()``), in registration order."""

_AT_EXIT: list = []
"""The :func:`free_all` registered with ``atexit`` by :func:`free_at_exit` (empty until then)."""


def register_cache(name: str, container):
    """Have :func:`free_all` empty ``container`` (a dict of shaders, batches, textures, or any object
    with ``clear()`` and ``len()``).  Modules call this once at import for their module-level caches."""
    _CACHES[name] = container
    return container


def free_cache(name: str) -> None:
    """Empty one registered cache (e.g. framebuffers of a GPU context that is going away)."""
    container = _CACHES.get(name)
    if container is not None:
        container.clear()


def cached_objects() -> dict[str, int]:
    """How many GPU objects each registered cache holds now (all 0 after :func:`free_all`)."""
    return {name: len(c) for name, c in _CACHES.items()}


def free_all() -> None:
    """Free every GPU object held at module level: the registered caches, last registered first.

    Blender's GPU module must outlive every ``gpu`` Python object, so this runs before it goes
    away: at process exit (:func:`free_at_exit`), when the add-on is disabled and before a file
    load.  Later calls rebuild what they need (shaders compile again on first use).
    """
    for c in reversed(list(_CACHES.values())):
        c.clear()


def free_at_exit() -> None:
    """Register :func:`free_all` with ``atexit`` (once).

    Every ``atexit`` function runs while the GPU module is alive: in the ``bpy`` module
    (measured with gdb, 5.0.1) the GPU module ends (``WM_exit_ex`` -> ``GPU_exit``) only
    when Python clears the ``bpy`` module, after all of them; in ``blender -b`` Blender
    ends Python before its GPU module (as its source reads; no executable to run here).
    What this prevents: a ``gpu`` object that lasts until the module clearing (a module
    cleared after ``bpy``'s, a reference cycle left to the last garbage collection) is
    freed on a dead GPU module, a crash at exit.
    """
    if not _AT_EXIT:
        atexit.register(free_all)
        _AT_EXIT.append(free_all)


def cancel_free_at_exit() -> None:
    """Undo :func:`free_at_exit` (the add-on's modules are being unloaded: a new copy re-registers)."""
    while _AT_EXIT:
        atexit.unregister(_AT_EXIT.pop())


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


def sync(fb, depth: bool = False) -> None:
    """Wait for the GPU: reading one pixel back forces the queued work to finish.

    ``depth``: ``fb`` has only a depth attachment, so its depth is read (reading the colour of
    such a framebuffer reads nothing and waits for nothing: the work would be timed later)."""
    with fb.bind():
        if depth:
            fb.read_depth(0, 0, 1, 1)
        else:
            fb.read_color(0, 0, 1, 1, 4, 0, "FLOAT")


class Timer:
    """Per-pass wall-clock timings in milliseconds, each read after a GPU sync."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self.times: dict[str, float] = {}

    @contextmanager
    def section(self, name: str, fb=None, depth: bool = False):
        """Time the block, then ``fb`` (``depth``: a depth-only one, see :func:`sync`) is synced."""
        start = time.perf_counter()
        try:
            yield
        finally:
            if self.enabled and fb is not None:
                sync(fb, depth)
            self.times[name] = self.times.get(name, 0.0) + (time.perf_counter() - start) * 1000.0


@contextmanager
def draw_state(*, depth_test="NONE", depth_write=False, cull="NONE", blend="NONE", color_write=True):
    """Set the fixed-function state of a pass's draws for the block, then put back the neutral state
    every pass starts from and leaves (no depth test or write, no culling, no blending, colour written,
    counter-clockwise front faces), also when a draw raises."""
    gpu.state.depth_test_set(depth_test)
    gpu.state.depth_mask_set(depth_write)
    gpu.state.face_culling_set(cull)
    gpu.state.blend_set(blend)
    if not color_write:
        gpu.state.color_mask_set(False, False, False, False)
    try:
        yield
    finally:
        gpu.state.face_culling_set("NONE")
        gpu.state.front_facing_set(False)
        gpu.state.color_mask_set(True, True, True, True)
        gpu.state.blend_set("NONE")
        gpu.state.depth_test_set("NONE")
        gpu.state.depth_mask_set(False)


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

VIEW_BLOCK = Struct(
    "ViewBlock",
    [
        Field("mat4", "view_proj", "world -> clip"),
        Field("mat4", "view", "world -> view"),
        Field("mat4", "inv_view_proj", "clip -> world"),
        Field("mat4", "proj", "view -> clip"),
        Field("vec4", "camera_pos", "xyz world position, w = 1 perspective / 0 orthographic"),
        Field("vec4", "size", "width, height, 1/width, 1/height"),
    ],
)
"""The camera of a frame, one per frame (G-buffer, SSAO)."""
VIEW_BLOCK_GLSL = VIEW_BLOCK.glsl()

LIGHT_DATA = Struct(
    "LightData",
    [
        Field("vec4", "position", "xyz world position, w = type: LIGHT_SUN, LIGHT_POINT, LIGHT_SPOT or LIGHT_AREA"),
        Field("vec4", "direction", "xyz unit direction the light shines along, w = cos(outer half angle)"),
        Field("vec4", "color", "rgb = colour * energy, w = cos(inner half angle)"),
        Field("float", "radius", "light size for soft shadows (a sun: tangent of its angular radius)"),
        Field("float", "casts_shadow", "1 casts shadows, 0 does not (the composite ignores its visibility layer)"),
        Field("float", "soft_radius2", "point and spot lights with soft falloff: radius^2, added to d^2"),
        Field("vec4", "axis_x", "area lights: xyz half the emitter's extent along its width (world), w = AREA_*"),
        Field("vec4", "axis_y", "area lights: xyz half its extent along its height, w = 1 / emitter area"),
    ],
    defines={"MAX_LIGHTS": MAX_LIGHTS}
    | {f"LIGHT_{name.upper()}": code for name, code in LIGHT_TYPE_CODE.items()}
    | {f"AREA_{name.upper()}": code for name, code in AREA_CODE.items()}
    | {"AREA_DISK_SIDES": AREA_DISK_SIDES},
)
LIGHT_BLOCK = Struct(
    "LightBlock",
    [
        Field(LIGHT_DATA, "lights", count=MAX_LIGHTS, count_name="MAX_LIGHTS"),
        Field("vec4", "ambient", "rgb ambient irradiance"),
        Field("int", "light_count", "lights[0 .. light_count - 1] are in use"),
    ],
)
"""Every light of a frame (the composite, the shadow maps' visibility pass)."""
LIGHT_BLOCK_GLSL = LIGHT_BLOCK.glsl()


class KeptUniformBuf:
    """A uniform buffer kept across frames: made on first use, rewritten only when its bytes change."""

    def __init__(self):
        self.ubo = None
        self.data = None

    def get(self, data: bytes) -> gpu.types.GPUUniformBuf:
        """The buffer, holding ``data``."""
        if self.ubo is None:
            self.ubo = gpu.types.GPUUniformBuf(data)
        elif data != self.data:
            self.ubo.update(data)
        self.data = data
        return self.ubo

    def free(self) -> None:
        self.ubo = self.data = None


def mat_std140(m: np.ndarray) -> np.ndarray:
    """A row-major numpy 4x4 as GLSL's column-major float32 layout."""
    return np.asarray(m, dtype=np.float32).T.reshape(-1)


def view_block(view) -> gpu.types.GPUUniformBuf:
    rec = VIEW_BLOCK.zeros()
    vp = np.asarray(view.view_proj, np.float32)
    rec["view_proj"] = vp.T  # mat4 fields hold columns
    rec["view"] = np.asarray(view.view_matrix, np.float32).T
    rec["inv_view_proj"] = np.linalg.inv(vp).T
    rec["proj"] = np.asarray(view.proj_matrix, np.float32).T
    rec["camera_pos"] = (*view.position, 1.0 if view.is_perspective else 0.0)
    rec["size"] = (view.width, view.height, 1.0 / view.width, 1.0 / view.height)
    return gpu.types.GPUUniformBuf(rec.tobytes())


def light_block(lights, ambient) -> gpu.types.GPUUniformBuf:
    if len(lights) > MAX_LIGHTS:
        raise ValueError(f"{len(lights)} lights: at most {MAX_LIGHTS} lights per frame are supported")
    rec = LIGHT_BLOCK.zeros()
    for rec_light, light in zip(rec["lights"], lights):
        rec_light["position"] = (*light.position, LIGHT_TYPE_CODE[light.type])
        rec_light["direction"] = (*light.direction, light.cos_outer)
        rec_light["color"] = (*(light.color * light.energy), light.cos_inner)
        rec_light["radius"] = light.radius
        rec_light["casts_shadow"] = 1.0 if light.cast_shadow else 0.0
        if light.soft_falloff and light.type in ("point", "spot"):
            rec_light["soft_radius2"] = light.radius**2
        if light.type == "area":
            half_x, half_y, code, radiance = area_emitter(light)
            rec_light["axis_x"] = (*half_x, code)
            rec_light["axis_y"] = (*half_y, radiance)
    rec["ambient"][:3] = ambient
    rec["light_count"] = len(lights)
    return gpu.types.GPUUniformBuf(rec.tobytes())


# -- full-screen passes ---------------------------------------------------------------------------

FULLSCREEN_VERTEX = "common/fullscreen_vert.glsl"
"""The one vertex stage of every full-screen pass: attribute ``pos`` (VEC2, clip space) in,
varying ``uv`` ([0, 1] over the viewport) out."""

PUSH_CONSTANT_LIMIT = 128
"""Bytes of push constants one shader may declare: Blender's limit (the least a Vulkan device
must offer); anything larger belongs in a uniform buffer."""

_PUSH_CONSTANT_SIZE = {"BOOL": 4, "INT": 4, "UINT": 4, "FLOAT": 4, "MAT3": 48, "MAT4": 64}
"""Bytes Blender counts for each push-constant type (vectors added below)."""
_PUSH_CONSTANT_SIZE.update({f"{kind}VEC{n}": 4 * n for kind in ("", "I", "U") for n in (2, 3, 4)})


def push_constant_bytes(push_constants: Sequence[tuple]) -> int:
    """Bytes Blender counts for ``(type, name[, array_size])`` push constants, in this order.

    The same sum ``GPUShaderCreateInfo.push_constant`` makes before it prints that 128 bytes
    are exceeded (``constants_calc_size`` in Blender's ``gpu_py_shader_create_info.cc``):
    padding between constants of different sizes, 4 bytes after a ``vec3``, plus the total
    modulo 16.  It is more than a tight layout needs and depends on the order (a ``vec3``
    then a scalar costs 12 bytes of padding), so a declaration that a tight count would
    pass can still be over Blender's limit."""
    total = last = 0
    for pc in push_constants:
        size = _PUSH_CONSTANT_SIZE[pc[0]]
        count = pc[2] if len(pc) > 2 else 0
        pad = 0
        if last and last != size:
            pack = 8 if size == 8 else 16
            pad = pack - last % pack if last < size else total % pack
        elif size == 12:
            pad = 4
        total += pad + size * max(1, count)
        last = size
    return total + total % 16


def fullscreen_shader(
    key: str,
    fragment: str | Sequence[str],
    *,
    samplers: Sequence[tuple[str, str]] = (),
    push_constants: Sequence[tuple] = (),
    uniform_bufs: Sequence[tuple[str, str]] = (),
    defines: Mapping[str, object] | None = None,
    typedefs: str | Sequence[str] = "",
    outputs: Sequence[tuple[str, str]] = (("VEC4", "out_color"),),
) -> gpu.types.GPUShader:
    """The cached shader of a full-screen pass (compiled once per process under ``key``).

    The vertex stage is :data:`FULLSCREEN_VERTEX` (drawn by :func:`draw_fullscreen`); the
    fragment stage reads ``uv`` and ``gl_FragCoord``.  ``fragment`` is one GLSL file of
    ``gpu_shaders/`` or several, concatenated in order (shared snippets first).

    - ``samplers``: ``(type, name)`` pairs, bound to slots 0, 1, ... in order;
    - ``push_constants``: ``(type, name)`` or ``(type, name, array_size)``, at most
      :data:`PUSH_CONSTANT_LIMIT` bytes in all (ValueError otherwise, before compiling);
    - ``uniform_bufs``: ``(struct type, name)`` pairs, slots 0, 1, ... in order; the structs
      come from ``typedefs`` (GLSL source, or several pieces concatenated);
    - ``defines``: ``{name: value}``, each value written with ``str`` (``None``: defined
      without a value); how Python hands the shader a constant both sides must agree on;
    - ``outputs``: ``(type, name)`` per colour attachment, slots 0, 1, ... in order.
    """
    size = push_constant_bytes(push_constants)
    if size > PUSH_CONSTANT_LIMIT:
        raise ValueError(
            f"shader {key!r}: {size} bytes of push constants, more than Blender's {PUSH_CONSTANT_LIMIT}: "
            "move some into a uniform buffer"
        )
    fragment_files = (fragment,) if isinstance(fragment, str) else tuple(fragment)
    typedef_source = typedefs if isinstance(typedefs, str) else "".join(typedefs)

    def build():
        info = gpu.types.GPUShaderCreateInfo()
        for name, value in (defines or {}).items():
            if value is None:
                info.define(name)
            else:
                info.define(name, str(value))
        if typedef_source:
            info.typedef_source(typedef_source)
        for slot, (typ, name) in enumerate(uniform_bufs):
            info.uniform_buf(slot, typ, name)
        for pc in push_constants:
            info.push_constant(*pc)
        for slot, (typ, name) in enumerate(samplers):
            info.sampler(slot, typ, name)
        info.vertex_in(0, "VEC2", "pos")
        info.vertex_out(interface("fullscreen_iface", ("smooth", "VEC2", "uv")))
        for slot, (typ, name) in enumerate(outputs):
            info.fragment_out(slot, typ, name)
        info.vertex_source(shader_source(FULLSCREEN_VERTEX))
        info.fragment_source(shader_source(*fragment_files))
        return info

    return cached_shader(key, build)


def set_push_constants(shader, push_constants: Sequence[tuple], values: Mapping[str, object]) -> None:
    """Set every declared ``(type, name[, array_size])`` push constant of the bound ``shader``
    to ``values[name]``, with the setter its type needs.

    Driven by the same declaration list the shader was built from, so a variant that
    declares fewer settings (one that would not use them) is set with exactly those."""
    for typ, name, *_ in push_constants:
        value = values[name]
        if typ == "BOOL":
            shader.uniform_bool(name, bool(value))
        elif typ.startswith(("INT", "IVEC", "UINT", "UVEC")):
            shader.uniform_int(name, value)
        else:
            shader.uniform_float(name, value)


_FULLSCREEN: dict[int, gpu.types.GPUBatch] = {}
register_cache("gpu_util.shaders", _SHADERS)
register_cache("gpu_util.fullscreen_batches", _FULLSCREEN)


def fullscreen_batch(shader) -> gpu.types.GPUBatch:
    """One triangle covering the screen; attribute ``pos`` (VEC2) in clip space."""
    key = id(shader)
    batch = _FULLSCREEN.get(key)
    if batch is None:
        from gpu_extras.batch import batch_for_shader

        batch = batch_for_shader(shader, "TRIS", {"pos": [(-1.0, -1.0), (3.0, -1.0), (-1.0, 3.0)]})
        _FULLSCREEN[key] = batch
    return batch


def draw_fullscreen(
    shader, framebuffer=None, size: tuple[int, int] | None = None, blend: str = "NONE", scissor=None
) -> None:
    """Run a full-screen pass: ``shader`` (bound, its inputs set) once over every pixel.

    With ``framebuffer`` and its ``size`` ``(width, height)``: into that target, viewport
    set to all of it, no depth test, blending ``blend`` (``NONE`` for every pass of the
    renderer but the soft shadow volumes, which add samples up; reset to ``NONE`` after).
    Without: into the framebuffer bound now, with the current viewport and state (the
    overlay's blit, which blends into Blender's own buffer).  ``scissor`` ``(x, y, width,
    height)`` (window coordinates, origin bottom left) limits the pass to that rectangle.
    """
    if framebuffer is None:
        fullscreen_batch(shader).draw(shader)
        return
    with framebuffer.bind():
        gpu.state.viewport_set(0, 0, size[0], size[1])
        gpu.state.depth_test_set("NONE")
        gpu.state.blend_set(blend)
        if scissor is not None:  # after the bind: binding a framebuffer resets the scissor box
            gpu.state.scissor_test_set(True)
            gpu.state.scissor_set(*(int(v) for v in scissor))
        try:
            fullscreen_batch(shader).draw(shader)
        finally:
            if scissor is not None:
                gpu.state.scissor_test_set(False)
            gpu.state.blend_set("NONE")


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
