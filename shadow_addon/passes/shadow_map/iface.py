"""The shadow-map shaders' interfaces: push constants, defines and uniform blocks."""

from __future__ import annotations

import numpy as np

from ...core import gpu_util
from .settings import FILTER_CODE, PCSS_MAX_RADIUS
from .slots import LAYOUT_CODE, MAX_SLOTS

SLOT_FLOATS = 28  # mat4 view_proj, vec4 axis, 4 floats of depth range and layer, 4 of texel size
SLOT_BLOCK_GLSL = f"""
#define MAX_SLOTS {MAX_SLOTS}
struct SlotData {{
  mat4 view_proj;        /* world -> clip of this slot's whole layer */
  vec4 axis;             /* distance along the slot axis: dot(axis.xyz, p) + axis.w */
  float near;            /* distance stored as depth 0 */
  float inv_range;       /* 1 / (far - near): the far distance stores depth 1 */
  float perspective;     /* 1 perspective (spot, cube face), 0 orthographic (sun) */
  float layer;           /* layer of the depth array */
  float texel_const;     /* world size of a texel: texel_const + texel_per_dist * distance */
  float texel_per_dist;
  float _pad0;
  float _pad1;
}};
struct LightSlots {{
  ivec4 faces_xy;        /* slots of the +X -X +Y -Y cube faces; a single slot is faces_xy.x (-1 = none) */
  ivec2 faces_z;         /* slots of the +Z -Z cube faces (-1 = none) */
  int slot_layout;       /* LAYOUT_SINGLE or LAYOUT_CUBE */
  int _pad;
}};
struct ShadowBlock {{
  SlotData slots[MAX_SLOTS];
  LightSlots lights[MAX_LIGHTS];
}};
"""

DEPTH_PUSH_CONSTANTS = (
    ("MAT4", "mvp"),  # raw mesh coordinates -> clip of the slot (model matrix included)
    ("VEC4", "axis"),  # distance along the slot axis of a raw mesh point: dot(xyz, p) + w
    ("FLOAT", "depth_near"),  # slot distance stored as depth 0
    ("FLOAT", "depth_inv_range"),  # 1 / (far - near): the slot's far distance stores 1
)
"""The depth pass's per-caster settings, one push constant each."""


VISIBILITY_PUSH_CONSTANTS = (
    ("INT", "light_index"),  # the light drawn: index into light_data.lights and its visibility layer
    ("INT", "kernel"),  # filter width in texels: PCF N x N, Poisson disc diameter, PCSS least diameter
    ("INT", "map_size"),  # texels across one layer of the depth array
    ("FLOAT", "bias_constant"),  # constant depth bias, texels along the light axis
    ("FLOAT", "bias_slope"),  # slope-scaled depth bias, texels per tan(angle between normal and light)
    ("FLOAT", "normal_offset"),  # lookup point moved off the surface along the normal, texels
)
"""The visibility pass's settings, one push constant each (24 bytes).  The one-pass shader
names its first one ``light_first``: the first of the lights its draw evaluates."""

SLOT_FRAME_FLOATS = 8  # vec4 right (xyz, w = texels per unit), vec4 up (xyz, w unused)
SLOT_FRAME_GLSL = """
struct SlotFrame {
  vec4 right; /* xyz: the slot view's x axis (world); w: texels per unit of view x (orthographic)
                 or of view x / distance (perspective) */
  vec4 up;    /* xyz: the slot view's y axis (world); w: unused */
};
struct SlotFrameBlock {
  SlotFrame frames[MAX_SLOTS];
  ivec4 footprint[MAX_LIGHTS]; /* per light: x, y, width, height (pixels) where its shadows can fall */
};
"""


def visibility_push_constants(filter_name: str, one_pass: bool = False) -> tuple:
    """The settings one filter's shader declares: ``hard`` takes one tap and has no ``kernel``."""
    pcs = tuple(pc for pc in VISIBILITY_PUSH_CONSTANTS if not (filter_name == "hard" and pc[1] == "kernel"))
    if one_pass:
        pcs = tuple(("INT", "light_first") if pc[1] == "light_index" else pc for pc in pcs)
    return pcs


def visibility_defines(filter_name: str) -> dict:
    """Defines of the visibility shader: its FILTER, and every constant Python shares with it."""
    defines = {"FILTER": FILTER_CODE[filter_name], "PCSS_MAX_RADIUS": float(PCSS_MAX_RADIUS)}
    defines.update({f"FILTER_{name.upper()}": code for name, code in FILTER_CODE.items()})
    defines.update({f"LAYOUT_{name.upper()}": code for name, code in LAYOUT_CODE.items()})
    return defines


def shadow_block_bytes(layouts: list, slots: list, size: int) -> tuple[bytes, np.ndarray]:
    """The ShadowBlock's bytes (SlotData records, then per light one LightSlots: 2 x 4 ints, the
    +X -X +Y -Y slots | +Z -Z slots, slot_layout, padding) and the slots' SlotFrame records."""
    data = np.zeros(MAX_SLOTS * SLOT_FLOATS, np.float32)
    frames = np.zeros(MAX_SLOTS * SLOT_FRAME_FLOATS, np.float32)
    faces = np.full((gpu_util.MAX_LIGHTS * 2, 4), -1, np.int32)
    index = 0
    for li, (layout, ls) in enumerate(zip(layouts, slots)):
        faces[2 * li + 1, 2:] = (LAYOUT_CODE[layout], 0)
        for fi, s in enumerate(ls):
            if s is None:
                continue
            rec = data[index * SLOT_FLOATS : (index + 1) * SLOT_FLOATS]
            rec[:16] = gpu_util.mat_std140(s.lookup_matrix(size))
            rec[16:20] = s.axis
            rec[20:24] = (s.near, 1.0 / (s.far - s.near), 1.0 if s.perspective else 0.0, s.layer)
            rec[24:28] = (s.texel_const, s.texel_per_dist, 0.0, 0.0)
            frame = frames[index * SLOT_FRAME_FLOATS : (index + 1) * SLOT_FRAME_FLOATS]
            frame[:3], frame[4:7] = s.view[0, :3], s.view[1, :3]
            frame[3] = s.texels_per_unit(size)
            faces[2 * li + fi // 4, fi % 4] = index
            index += 1
    return data.tobytes() + faces.tobytes(), frames


def slot_frame_bytes(frames: np.ndarray, rects: list, width: int, height: int) -> bytes:
    """The SlotFrameBlock's bytes: the slots' frames, then per light its footprint (lights without
    one: the whole view)."""
    boxes = np.zeros((gpu_util.MAX_LIGHTS, 4), np.int32)
    boxes[:, 2:] = (width, height)
    for li, r in enumerate(rects):
        if r is not None:
            boxes[li] = r
    return frames.tobytes() + boxes.tobytes()
