"""Shadow maps: one depth texture array for every light, filtered lookups from the G-buffer.

Per frame:

1. **Light slots** (numpy, :mod:`.slots`).  A sun gets one orthographic slot fitted around the
   shadow casters, a spot light (cone up to 120 degrees) one perspective slot narrowed to the
   casters, a point light (or a wider spot) up to six cube faces, each narrowed to the casters it
   sees; faces that see no caster get no layer.  Windows are square and padded by the filter's
   reach.  The floor casts only for a light below its plane.
2. **Depth pass** (:mod:`.draw`): one ``DEPTH_COMPONENT32F`` 2D texture array, one framebuffer per
   layer; the casters are drawn into each slot storing *linear* distance along the slot axis.
   Faces turned away from the light are culled where that stores the same depths (:mod:`.caps`),
   triangle chunks outside a slot's frustum are skipped (:mod:`.chunks`).  When nothing the maps
   depend on changed since the last frame the pass is skipped.
3. **Visibility pass** (:mod:`.shaders`): full-screen draws read the G-buffer position and
   normal and write one layer of an ``R16F`` texture array per light (1 = lit), the technique's
   result.  Filters: ``hard``, ``pcf`` (N x N), ``poisson`` (rotated Poisson disc) and ``pcss``
   (soft shadows from the light's ``radius``).  Bias: normal offset, an exact receiver-plane depth
   per tap, and a constant + slope-scaled remainder, all measured in texels of the map at the
   receiver (see ``gpu_shaders/shadow_map/visibility_lib.glsl``).

Where each part lives:

- plain numpy, importable without Blender or a GPU: :mod:`.settings` (the ``Setting`` rows),
  :mod:`.slots` (slots, frusta, support points, sizes, footprints), :mod:`.caps` (hole caps and
  the face-culling decision), :mod:`.chunks` (Morton-ordered triangle chunks), :mod:`.enclosure`
  (a camera inside a closed caster: the lights that light nothing it sees);
- the shaders' interfaces (push constants, defines, uniform blocks): :mod:`.iface`;
- GPU side: :mod:`.shaders`, :mod:`.targets` (textures, framebuffers, uniform buffers,
  batches), :mod:`.draw` (the depth pass's draws), :mod:`.technique` (:class:`ShadowMap` and
  its frame's steps).

This package's ``__init__`` imports only the plain-numpy modules; the GPU-side names
(``ShadowMap``, the shaders, ...) load on first access, so ``shadow_addon.passes.shadow_map.slots``
imports without ``bpy``.
"""

from __future__ import annotations

from .caps import caps_facing, face_culling, hole_caps, outside_bounds
from .chunks import CHUNK_GRID, CHUNK_TRIANGLES, chunk_ranges, morton_chunks
from .settings import FILTER_CODE, FILTERS, MAX_KERNEL, MAX_SIZE, MIN_SIZE, PCSS_MAX_RADIUS, SETTINGS, margin_texels
from .slots import (
    CUBE_FACES,
    CUBE_SPOT_ANGLE,
    LAYOUT_CODE,
    MAX_SLOTS,
    SCREEN_SIZE_STEP,
    SCREEN_TEXELS_PER_PIXEL,
    Slot,
    box_corners,
    frustum,
    light_below_plane,
    light_slots,
    plan_slots,
    scene_box,
    screen_map_size,
    shadow_footprint,
    support_points,
    union_rect,
    world_support,
)

_IFACE = (
    "DEPTH_PUSH_CONSTANTS",
    "VISIBILITY_PUSH_CONSTANTS",
    "SHADOW_BLOCK",
    "SLOT_FRAME_BLOCK",
    "visibility_push_constants",
    "visibility_defines",
    "shadow_block",
)
_SHADERS = ("PASS_LIGHTS", "depth_shader", "visibility_shader", "fused_visibility_shader", "copy_shader")


def __getattr__(name: str):
    """The GPU-side names, imported on first use (they need ``bpy``)."""
    if name == "ShadowMap":
        from .technique import ShadowMap

        return ShadowMap
    if name in _SHADERS:
        from . import shaders

        return getattr(shaders, name)
    if name in _IFACE:
        from . import iface

        return getattr(iface, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "CHUNK_GRID",
    "CHUNK_TRIANGLES",
    "CUBE_FACES",
    "CUBE_SPOT_ANGLE",
    "FILTERS",
    "FILTER_CODE",
    "LAYOUT_CODE",
    "MAX_KERNEL",
    "MAX_SIZE",
    "MAX_SLOTS",
    "MIN_SIZE",
    "PCSS_MAX_RADIUS",
    "SCREEN_SIZE_STEP",
    "SCREEN_TEXELS_PER_PIXEL",
    "SETTINGS",
    "Slot",
    "box_corners",
    "caps_facing",
    "chunk_ranges",
    "face_culling",
    "frustum",
    "hole_caps",
    "light_below_plane",
    "light_slots",
    "margin_texels",
    "morton_chunks",
    "outside_bounds",
    "plan_slots",
    "scene_box",
    "screen_map_size",
    "shadow_footprint",
    "support_points",
    "union_rect",
    "world_support",
    *_IFACE,
    *_SHADERS,
    "ShadowMap",
]
