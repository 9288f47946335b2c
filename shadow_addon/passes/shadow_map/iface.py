"""The shadow-map shaders' interfaces, each declared once (:mod:`shadow_addon.core.shader_iface`).

- push constants: the depth pass's (:data:`DEPTH_PUSH_CONSTANTS`) and the visibility passes'
  (:data:`VISIBILITY_PUSH_CONSTANTS`), whose settings come from their ``Setting`` rows
  (``glsl=``) in :mod:`.settings`; :meth:`~shadow_addon.core.shader_iface.PushConstants.values`
  fills a draw's values from the resolved settings plus what the frame computes;
- defines (:func:`visibility_defines`): the filter from its ``Setting`` row (``define="FILTER"``:
  ``FILTER`` and ``FILTER_<NAME>``), ``LAYOUT_*`` and ``PCSS_MAX_RADIUS``;
- uniform blocks: :data:`SHADOW_BLOCK` (``ShadowBlock``: ``SlotData`` per slot, ``LightSlots`` per
  light) and :data:`SLOT_FRAME_BLOCK` (``SlotFrameBlock``: ``SlotFrame`` per slot and each light's
  footprint), each a :class:`~shadow_addon.core.shader_iface.Struct` that writes its GLSL
  (:data:`SHADOW_BLOCK_GLSL`, :data:`SLOT_FRAME_GLSL`) and packs its bytes
  (:func:`shadow_block`, :func:`slot_frame_bytes`).

``MAX_LIGHTS`` is the shared light block's (``core.gpu_util``, whose GLSL defines it): the shaders
declare ``gpu_util.LIGHT_BLOCK_GLSL`` before these blocks.
"""

from __future__ import annotations

import numpy as np

from ...core.gpu_util import MAX_LIGHTS
from ...core.shader_iface import Field, PushConstants, Struct, Uniform, glsl_typedefs, setting_defines, setting_uniforms
from .settings import PCSS_MAX_RADIUS, SETTINGS
from .slots import LAYOUT_CODE, MAX_SLOTS

# -- push constants -------------------------------------------------------------------------------

DEPTH_PUSH_CONSTANTS = PushConstants(
    Uniform("MAT4", "mvp", "raw mesh coordinates -> clip of the slot (model matrix included)"),
    Uniform("VEC4", "axis", "distance along the slot axis of a raw mesh point: dot(xyz, p) + w"),
    Uniform("FLOAT", "depth_near", "slot distance stored as depth 0"),
    Uniform("FLOAT", "depth_inv_range", "1 / (far - near): the slot's far distance stores 1"),
)
CUTOUT_PUSH_CONSTANTS = PushConstants(
    *DEPTH_PUSH_CONSTANTS.uniforms,
    Uniform("FLOAT", "alpha_clip", "no depth where alpha_tex's opacity at the UVs is below this (0: no cut)"),
)
"""The cut-out depth pass's settings: the depth pass's and the opacity cut."""
"""The depth pass's per-caster values, one push constant each."""

_SETTING = setting_uniforms(SETTINGS)
VISIBILITY_PUSH_CONSTANTS = PushConstants(
    Uniform("INT", "light_index", "the light drawn: index into light_data.lights and its visibility layer"),
    _SETTING["kernel"],
    Uniform("INT", "map_size", "texels across one layer of the depth array"),
    _SETTING["bias_constant"],
    _SETTING["bias_slope"],
    _SETTING["normal_offset"],
    Uniform(
        "INT",
        "pcf_lights",
        "pcss, the per-light shader: 1 when this light's penumbra is under pcf_below pixels: filtered with PCF, no "
        "blocker search (the one-pass shader takes the define PCF_MASK instead)",
    ),
)
"""The visibility pass's settings, one push constant each (28 bytes).  The one-pass shader
names its first one ``light_first``: the first of the lights its draw evaluates."""


def visibility_push_constants(filter_name: str, one_pass: bool = False) -> PushConstants:
    """The push constants one filter's shader declares: ``hard`` takes one tap and has no ``kernel``; only
    ``pcss`` has ``pcf_lights``."""
    pcs = VISIBILITY_PUSH_CONSTANTS.without("kernel") if filter_name == "hard" else VISIBILITY_PUSH_CONSTANTS
    if filter_name != "pcss" or one_pass:
        pcs = pcs.without("pcf_lights")
    if one_pass:
        pcs = pcs.renamed("light_index", "light_first", "the first of the lights this draw evaluates")
    return pcs


def visibility_defines(filter_name: str) -> dict:
    """Defines of the visibility shader: its FILTER (and every FILTER_*), and the constants Python shares."""
    defines = setting_defines(SETTINGS, {"filter": filter_name})
    defines["PCSS_MAX_RADIUS"] = float(PCSS_MAX_RADIUS)
    defines.update({f"LAYOUT_{name.upper()}": code for name, code in LAYOUT_CODE.items()})
    return defines


# -- uniform blocks -------------------------------------------------------------------------------

SLOT_DATA = Struct(
    "SlotData",
    [
        Field("mat4", "view_proj", "world -> clip of this slot's whole layer"),
        Field("vec4", "axis", "distance along the slot axis: dot(axis.xyz, p) + axis.w"),
        Field("float", "near", "distance stored as depth 0"),
        Field("float", "inv_range", "1 / (far - near): the far distance stores depth 1"),
        Field("float", "perspective", "1 perspective (spot, cube face), 0 orthographic (sun)"),
        Field("float", "layer", "layer of the depth array"),
        Field("float", "texel_const", "world size of a texel: texel_const + texel_per_dist * distance"),
        Field("float", "texel_per_dist"),
    ],
    "One shadow-map slot (layer): how a world point is looked up in it.",
)
LIGHT_SLOTS = Struct(
    "LightSlots",
    [
        Field("ivec4", "faces_xy", "slots of the +X -X +Y -Y cube faces; a single slot is faces_xy.x (-1 = none)"),
        Field("ivec2", "faces_z", "slots of the +Z -Z cube faces (-1 = none)"),
        Field(
            "int",
            "slot_layout",
            "LAYOUT_SINGLE, LAYOUT_CUBE, LAYOUT_CASCADE (faces_xy: up to 4 cascades) or LAYOUT_SAMPLES (faces_xy, "
            "faces_z: up to 6 points of the light, each its first slot * 64 + the mask of its cube faces with a slot)",
        ),
        Field(
            "float",
            "cascade_blend",
            "cascades: share of each one's depth range, from the previous one's end (0 for the first), "
            "before its end where it blends into the next",
        ),
        Field("vec4", "eye_axis", "cascades: a world point's view depth, dot(eye_axis.xyz, p) + eye_axis.w"),
        Field("vec4", "cascade_end", "cascades: the view depth where each one ends (1e30 past the last)"),
    ],
    "One light's slots (64 bytes: the block stays within the 16 KiB every GL implementation allows).",
)
SHADOW_BLOCK = Struct(
    "ShadowBlock",
    [
        Field(SLOT_DATA, "slots", count=MAX_SLOTS, count_name="MAX_SLOTS"),
        Field(LIGHT_SLOTS, "lights", count=MAX_LIGHTS, count_name="MAX_LIGHTS"),
    ],
    "The shadow_data uniform block: every slot, then every light's slots.",
    defines={"MAX_SLOTS": MAX_SLOTS},
)
SHADOW_BLOCK_GLSL = glsl_typedefs(SHADOW_BLOCK)

SLOT_FRAME = Struct(
    "SlotFrame",
    [
        Field(
            "vec4",
            "right",
            "xyz: the slot view's x axis (world); w: texels per unit of view x (orthographic) or of "
            "view x / distance (perspective)",
        ),
        Field("vec4", "up", "xyz: the slot view's y axis (world); w: unused"),
        Field("vec4", "origin", "xyz: the point of a sampled light this slot is drawn from; w: unused"),
    ],
    "A slot's view axes, for the receiver plane's closed-form gradient (one-pass shader).",
)
SLOT_FRAME_BLOCK = Struct(
    "SlotFrameBlock",
    [
        Field(SLOT_FRAME, "frames", count=MAX_SLOTS, count_name="MAX_SLOTS"),
        Field(
            "ivec4",
            "footprint",
            "per light: x, y, width, height (pixels) where its shadows can fall",
            count=MAX_LIGHTS,
            count_name="MAX_LIGHTS",
        ),
    ],
    "The slot_frames uniform block of the one-pass visibility shader.",
)
SLOT_FRAME_GLSL = glsl_typedefs(SLOT_FRAME_BLOCK)
"""The one-pass shader's extra typedefs (it also declares :data:`SHADOW_BLOCK_GLSL`, which defines
``MAX_SLOTS``)."""


def shadow_block(layouts: list, slots: list, size: int) -> tuple[np.ndarray, np.ndarray]:
    """``(ShadowBlock record, SlotFrameBlock record)`` of a frame's slots: the slots numbered in order,
    each light's slot indices and layout; the frame block's footprints are left for
    :func:`slot_frame_bytes` (``.tobytes()`` of a record is what ``GPUUniformBuf`` takes)."""
    block, frames = SHADOW_BLOCK.zeros(), SLOT_FRAME_BLOCK.zeros()
    data, lights, frame = block["slots"], block["lights"], frames["frames"]
    lights["faces_xy"], lights["faces_z"] = -1, -1
    lights["cascade_end"] = 1e30
    index = 0
    for li, (layout, ls) in enumerate(zip(layouts, slots)):
        lights["slot_layout"][li] = LAYOUT_CODE[layout]
        points = []  # a sampled light's points: [first slot, mask of the cube faces with a slot]
        for fi, s in enumerate(ls):
            if s is None:
                continue
            data["view_proj"][index] = s.lookup_matrix(size).T  # a mat4 field holds columns
            data["axis"][index] = s.axis
            data["near"][index], data["inv_range"][index] = s.near, 1.0 / (s.far - s.near)
            data["perspective"][index], data["layer"][index] = (1.0 if s.perspective else 0.0), s.layer
            data["texel_const"][index], data["texel_per_dist"][index] = s.texel_const, s.texel_per_dist
            frame["right"][index] = (*s.view[0, :3], s.texels_per_unit(size))
            frame["up"][index, :3] = s.view[1, :3]
            if s.sample is not None:
                frame["origin"][index, :3] = s.sample.position
            if s.cascade is not None:
                lights["eye_axis"][li] = s.cascade.eye_axis
                lights["cascade_end"][li, fi] = s.cascade.end if fi < len(ls) - 1 else 1e30
                lights["cascade_blend"][li] = s.cascade.blend
            if layout == "samples":  # per point of the light: its first slot * 64 + its cube faces' mask
                if fi == 0 or s.sample is not ls[fi - 1].sample:
                    points.append([index, 0])
                points[-1][1] |= 1 << s.face
            elif fi < 4:
                lights["faces_xy"][li, fi] = index
            else:
                lights["faces_z"][li, fi - 4] = index
            index += 1
        for j, (first, mask) in enumerate(points):
            lights["faces_xy" if j < 4 else "faces_z"][li, j % 4] = first * 64 + mask
    return block, frames


def slot_frame_bytes(frames: np.ndarray, rects: list, width: int, height: int) -> bytes:
    """The SlotFrameBlock's bytes: ``frames`` (from :func:`shadow_block`) with each light's footprint
    (lights without one, or past ``rects``: the whole view)."""
    frames = frames.copy()
    boxes = frames["footprint"]
    boxes[:] = (0, 0, width, height)
    for li, r in enumerate(rects):
        if r is not None:
            boxes[li] = r
    return frames.tobytes()
