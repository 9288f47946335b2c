"""Shadow volumes' shader interfaces, declared once in Python (:mod:`shadow_addon.core.shader_iface`).

- :data:`VOLUME_BLOCK`: the ``VolumeBlock`` uniform block every volume shader reads as ``vol``,
  one :class:`~shadow_addon.core.shader_iface.Struct` that writes its GLSL text (``typedef_source``)
  and its std140 numpy layout; :func:`volume_block` fills it by field name.
- the push constants of each shader (:data:`VOLUME_PUSH_CONSTANTS`, ...), set through
  :meth:`PushConstants.values` and ``gpu_util.set_push_constants``.  None of the technique's
  settings reaches a shader as it is (``bias`` becomes ``vol.depth_bias`` in scene units, ``samples``
  the resolve's ``weight`` 1/N, ``casters`` the per-object ``vol.front_only``), so no ``Setting``
  row carries ``glsl``/``define``: every value here is computed by the frame.
- the constants GLSL shares with Python, as defines: the counting modes, the data-texture layout,
  the resolve's threshold (:data:`COUNTING_DEFINES`, :data:`DATA_DEFINES`, :data:`RESOLVE_DEFINES`;
  ``CLIP_PLANES`` comes with the block).

Plain data and numpy: importable without Blender (``tests/unit/test_shadow_volume_interface.py``).
"""

from __future__ import annotations

import numpy as np

from ...core.shader_iface import Field, PushConstants, Struct, Uniform
from .planning import CLIP_PLANES, COUNT_EPS, MAX_SAMPLES

DATA_SHIFT = 12
DATA_WIDTH = 1 << DATA_SHIFT
"""Width of the all-edges mesh data textures (index i sits at (i % width, i // width)); the shaders
get both as defines."""

COUNT_ZFAIL, COUNT_FOG, COUNT_ZPASS = 0, 1, 2
"""``VolumeBlock.count_mode``: faces behind the test point (z-fail), the debug fog, faces in front
of it (z-pass); the fragment shader gets them as defines."""

COUNTING_DEFINES = {"COUNT_ZFAIL": COUNT_ZFAIL, "COUNT_FOG": COUNT_FOG, "COUNT_ZPASS": COUNT_ZPASS}
DATA_DEFINES = {"DATA_SHIFT": DATA_SHIFT, "DATA_WIDTH": DATA_WIDTH}
RESOLVE_DEFINES = {"COUNT_EPS": COUNT_EPS}

VOLUME_BLOCK = Struct(
    "VolumeBlock",
    [
        Field("mat4", "mvp", "raw mesh coordinates -> clip, infinite far plane"),
        Field("vec4", "depth_obj", "row: mesh point (homogeneous) -> view depth (distance along the view axis)"),
        Field("vec4", "depth_world", "row: world point -> view depth"),
        Field("vec4", "light", "light in mesh coordinates: (position, 1) or (direction towards the sun, 0)"),
        Field("float", "plane_tolerance", "a face whose plane passes this close to the light is edge-on: no shadow"),
        Field("float", "orientation", "+1, or -1 for a mirroring model matrix (it turns the windings)"),
        Field("float", "depth_bias", "test point moved this far towards the camera (view depth units)"),
        Field("int", "count_mode", "COUNT_ZFAIL: faces behind the test point; COUNT_ZPASS: in front; COUNT_FOG: debug"),
        Field("int", "edge_records", "all-edges: instances below this are edge records, the rest caster triangles"),
        Field("int", "front_only", "all-edges: 1: only light-facing faces cast (closed mesh, light outside it)"),
        Field(
            "vec4",
            "clip_planes",
            "silhouette z-pass: keep dot(plane, mesh point) >= 0 (gl_ClipDistance)",
            count=CLIP_PLANES,
            count_name="CLIP_PLANES",
        ),
    ],
    doc="one mesh object and one light (sample) in one counting mode",
    defines={"CLIP_PLANES": CLIP_PLANES},
)


def volume_block(
    *,
    mvp,
    depth_obj,
    depth_world,
    light,
    plane_tolerance,
    orientation,
    depth_bias,
    count_mode,
    edge_records,
    front_only,
    clip_planes=None,
) -> bytes:
    """The bytes of one ``VolumeBlock``, every field by name (``mvp`` row-major as numpy writes it;
    ``clip_planes`` (CLIP_PLANES, 4) in mesh coordinates, zero when not clipping)."""
    block = VOLUME_BLOCK.zeros()
    block["mvp"] = np.asarray(mvp, np.float32).T  # a mat4 field holds columns
    block["depth_obj"] = depth_obj
    block["depth_world"] = depth_world
    block["light"] = light
    block["plane_tolerance"] = plane_tolerance
    block["orientation"] = orientation
    block["depth_bias"] = depth_bias
    block["count_mode"] = int(count_mode)
    block["edge_records"] = int(edge_records)
    block["front_only"] = int(front_only)
    if clip_planes is not None:
        block["clip_planes"] = clip_planes
    return block.tobytes()


# -- push constants: all computed per draw -----------------------------------------------------------

VOLUME_PUSH_CONSTANTS = PushConstants(
    Uniform("INT", "instance_offset", "first instance of this draw (edge records, then caster triangles)")
)
SILHOUETTE_PUSH_CONSTANTS = PushConstants(
    Uniform("FLOAT", "group_weight", "|weight| of this draw's volume triangles (the sign is in their winding)")
)
INSTANCED_PUSH_CONSTANTS = PushConstants(
    Uniform("INT", "n_vertices", "the mesh's vertices V: a code is instance * 4V + 2 * vertex + (weight - 1)")
)
INSTANCE_TEXELS = 16
"""RGBA32F texels per instance in the instanced silhouette draw's instance texture (DATA_WIDTH wide): the mvp's
4 columns, the depth row, the light in mesh coordinates, the 6 clip planes (mesh coordinates), 4 unused."""
RESOLVE_PUSH_CONSTANTS = PushConstants(
    Uniform("FLOAT", "weight", "share of the light this sample stands for where samples are not weighed"),
    Uniform("INT", "sample_index", "soft shadows: sample_data entry of channel 0, weighed per pixel; -1: weight"),
    Uniform("INT", "channels", "soft shadows: samples sample_index.. whose counts are channels 0.. of counts (1-4)"),
)

SAMPLE_KIND = {"direction": 0, "sphere": 1, "area": 2}
"""How a light sample weighs at a receiver (SampleBlock.kind): a sun's direction by cos_r, a point or spot
light's sphere by cos_r / d^2, an area light's emitter point by cos_r cos_e / d^2."""
SAMPLE_BLOCK = Struct(
    "SampleBlock",
    [
        Field(
            "vec4",
            "points",
            "xyz: a sample's position (a sun: its unit direction towards the sun)",
            count=MAX_SAMPLES,
            count_name="MAX_SAMPLES",
        ),
        Field("vec4", "emit_axis", "xyz: the direction an area light shines along"),
        Field("int", "count", "samples in use"),
        Field("int", "kind", "SAMPLE_DIRECTION, SAMPLE_SPHERE or SAMPLE_AREA"),
    ],
    defines={"MAX_SAMPLES": MAX_SAMPLES} | {f"SAMPLE_{k.upper()}": v for k, v in SAMPLE_KIND.items()},
)
"""The points of one light's shape its soft shadow is cast from: the resolve weighs each pass at a pixel by
that point's share of the light the pixel receives (so a big, near light's penumbra is what Cycles shows,
not the unweighted share of its points)."""

# -- samplers and varyings of each stage ---------------------------------------------------------------

VOLUME_SAMPLERS = ("vertices", "signs", "triangles", "records", "g_position")
"""all-edges volume shader (FLOAT_2D, slots in this order): mesh data textures, face signs, G-buffer."""
SIGN_SAMPLERS = ("planes",)
SILHOUETTE_SAMPLERS = ("g_position",)
INSTANCED_SAMPLERS = ("g_position", "vertices", "instance_data")
"""The instanced silhouette shader: G-buffer, the mesh's vertices (a data texture), per-instance data."""
RESOLVE_SAMPLERS = ("counts", "g_position", "g_normal")

VOLUME_VARYINGS = (("smooth", "VEC2", "depth_h"), ("flat", "FLOAT", "weight"))
"""(view depth, w) of the volume point and its signed weight, for volume_frag.glsl."""
SIGN_VARYINGS = (("flat", "FLOAT", "face_s"),)
