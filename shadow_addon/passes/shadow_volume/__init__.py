"""Shadow volumes: exact hard shadows on closed, open and non-manifold meshes (``--technique shadow-volume``).

Method (docs/shadow_volume.md has the derivation and the correctness arguments):

1. **Adjacency, once per mesh** (:mod:`.adjacency`, numpy): edge records (an edge's vertices and
   up to two of its faces with their walking direction) and face planes.  Every triangle is its
   own occluder, so the count of volumes containing a point is the number of triangles between it
   and the light - exact on any mesh.  Each edge's quad carries the multiplicity ``m = sum d * s``
   of its faces (``s``: faces the light / away / edge-on); an edge with ``m = 0`` adds nothing.
   Closed, consistently oriented meshes with the light outside their bounds take the classic path
   (light-facing triangles only), which is exact there.
2. **Volumes** (``method``): ``silhouette`` (default) finds every face's sign and every record's
   ``m`` per object and light sample in numpy and draws only the records with ``m != 0`` (and the
   caps where z-fail needs them); ``all-edges`` computes the signs in a GPU pass and instances every
   edge record and caster triangle, collapsing the rest in the vertex shader.
3. **Counting without a stencil**: volume faces add +-weight into an R32F target with additive
   blending, compared in the fragment stage against the G-buffer world position.  z-fail counts
   faces behind the biased test point (with caps); z-pass, taken by the silhouette method where the
   object's box provably misses the hull of the near-plane rectangle and the light, counts faces in
   front of it without caps.  A resolve pass turns "count != 0" into the light's visibility layer.

The package, by what each module needs:

- plain numpy, importable without Blender: :mod:`.adjacency` (edges, multiplicities' ``d``),
  :mod:`.planning` (silhouettes, volume triangles, the z-pass hull test, clip planes, matrices,
  the debug picture), :mod:`.interface` (the VolumeBlock, push constants and defines, declared once
  with :mod:`shadow_addon.core.shader_iface`), :mod:`.frame` (the per-frame state of ``run``);
- GPU: :mod:`.shaders` (shaders, mesh data textures and vertex buffers), :mod:`.counting` (the
  counting passes and the resolve), :mod:`.technique` (:class:`ShadowVolume`);
- Blender's ``bmesh``: :mod:`.bmesh_check` (the adjacency built a second way, for tests and the
  benchmark).

Importing this package imports only the plain-numpy names; :class:`ShadowVolume` and the GPU
names below load their modules (and Blender) on first use.
"""

from __future__ import annotations

from .adjacency import Adjacency, build_adjacency, caster_mask
from .planning import (
    CASTER_MODES,
    CLIP_PLANES,
    COUNT_EPS,
    COUNTINGS,
    FAR_EPSILON,
    MAX_SAMPLES,
    METHODS,
    PLANE_TOLERANCE,
    ZPASS_MARGIN,
    box_corners,
    clip_box_planes,
    debug_image,
    invertible,
    light_in_object,
    near_rectangle,
    outside_hull,
    receiver_box_planes,
    volume_projection,
    zpass_hull,
)

_TECHNIQUE = ("ShadowVolume",)
_SHADERS = ("SilhouetteMesh", "VolumeMesh")
_BMESH = ("build_adjacency_bmesh",)


def __getattr__(name: str):
    """The names that need Blender (``gpu``, ``bmesh``), from their modules on first use."""
    if name in _TECHNIQUE:
        from . import technique as module
    elif name in _SHADERS:
        from . import shaders as module
    elif name in _BMESH:
        from . import bmesh_check as module
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(module, name)


__all__ = [
    "Adjacency",
    "build_adjacency",
    "caster_mask",
    "CASTER_MODES",
    "CLIP_PLANES",
    "COUNTINGS",
    "COUNT_EPS",
    "FAR_EPSILON",
    "MAX_SAMPLES",
    "METHODS",
    "PLANE_TOLERANCE",
    "ZPASS_MARGIN",
    "box_corners",
    "clip_box_planes",
    "debug_image",
    "invertible",
    "light_in_object",
    "near_rectangle",
    "outside_hull",
    "receiver_box_planes",
    "volume_projection",
    "zpass_hull",
    *_TECHNIQUE,
    *_SHADERS,
    *_BMESH,
]
