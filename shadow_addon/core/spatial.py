"""Spatial order and normal cones of triangle chunks (plain numpy, no Blender).

:func:`morton_codes` is the Z-order both the merge buckets (``render/merge.py``) and the shadow map's chunks
(``passes/shadow_map/chunks.py``) sort by.  :func:`chunk_cones` cuts a mesh's triangles, in Morton order of
their centroids, into chunks of :data:`CONE_TRIANGLES` and bounds each chunk by a sphere and a cone of its face
normals; :func:`back_facing` says which chunks face wholly away from an eye.  The G-buffer leaves those out of
a big closed mesh's draw (``passes/gbuffer.py``) where it culls back faces anyway: the GPU would have dropped
every one of their triangles, but only after transforming and setting each up (2M triangles on llvmpipe: about
a third of the pass).
"""

from __future__ import annotations

import numpy as np

CONE_MIN_TRIANGLES = 65536
"""A material group with at least this many triangles is drawn in Morton order and tested per chunk; below, the
test would cost more than the triangles it saves."""
CONE_TRIANGLES = 2048
"""Triangles per chunk whose normal cone is tested (a 3 m sphere of 2M triangles: chunks about 20 cm across, their
normals within a few degrees)."""
CONE_GRID_LEVELS = 5
"""Octree levels of the grid the centroids are sorted on (5: 32 cells per axis)."""
NEVER = 2.0
"""A cone's sine where its normals span a half-space or more (or a chunk has no area): never back-facing."""


def morton_codes(cells: np.ndarray, levels: int) -> np.ndarray:
    """Morton (Z-order) codes of integer cells ``(N, 3)`` in ``0 .. 2**levels - 1``: bit ``b`` of axis ``a``
    goes to bit ``3 b + a``, so a code's top ``3 k`` bits name its octree node at level ``k``."""
    cells = np.asarray(cells, np.int64)
    code = np.zeros(len(cells), np.int64)
    for bit in range(levels):
        for axis in range(3):
            code |= ((cells[:, axis] >> bit) & 1) << (3 * bit + axis)
    return code


def morton_order(points: np.ndarray, levels: int = CONE_GRID_LEVELS) -> np.ndarray:
    """The stable permutation that sorts ``points`` ``(N, 3)`` by the Morton code of their cell on a grid of
    ``2**levels`` cells per axis over their box."""
    points = np.asarray(points, np.float64)
    if len(points) == 0:
        return np.zeros(0, np.int64)
    lo, hi = points.min(axis=0), points.max(axis=0)
    top = (1 << levels) - 1
    cells = np.clip(((points - lo) / np.maximum(hi - lo, 1e-12) * (top + 1)).astype(np.int64), 0, top)
    return np.argsort(morton_codes(cells, levels), kind="stable")


def chunk_cones(corners: np.ndarray, chunk: int = CONE_TRIANGLES) -> np.ndarray:
    """Per chunk of ``chunk`` consecutive triangles of ``corners`` ``(T, 3, 3)`` (already in spatial order): its
    bounding sphere and the cone of its faces' normals, ``(C, 8)``: centre (3), radius, unit axis (3) and the
    sine of the cone's half-angle (:data:`NEVER` when that is 90 degrees or more).  Zero-area triangles draw no
    pixel and are left out of the cone."""
    corners = np.asarray(corners, np.float64)
    t = len(corners)
    if t == 0:
        return np.zeros((0, 8))
    starts = np.arange(0, t, chunk)
    lo = np.minimum.reduceat(corners.min(axis=1), starts)
    hi = np.maximum.reduceat(corners.max(axis=1), starts)
    centre = (lo + hi) / 2.0
    radius = np.linalg.norm(hi - lo, axis=1) / 2.0  # the box's half-diagonal holds every corner
    n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(n, axis=1)
    area = length > 0.0
    unit = np.where(area[:, None], n / np.where(area, length, 1.0)[:, None], 0.0)
    axis = np.add.reduceat(unit, starts)
    axis_len = np.linalg.norm(axis, axis=1)
    axis = axis / np.where(axis_len > 0.0, axis_len, 1.0)[:, None]
    chunk_of = np.repeat(np.arange(len(starts)), np.diff(np.append(starts, t)))
    cos = np.where(area, np.einsum("ij,ij->i", unit, axis[chunk_of]), 1.0)
    cos_min = np.minimum.reduceat(cos, starts)
    ok = (axis_len > 0.0) & (cos_min > 0.0) & np.add.reduceat(area.astype(np.int64), starts).astype(bool)
    sin = np.where(ok, np.sqrt(np.clip(1.0 - cos_min**2, 0.0, 1.0)), NEVER)
    return np.concatenate([centre, radius[:, None], axis, sin[:, None]], axis=1)


def back_facing(cones: np.ndarray, eye=None, direction=None, margin: float = 1e-4) -> np.ndarray:
    """Per chunk of ``cones`` (:func:`chunk_cones`, mesh coordinates), whether every triangle of it faces away
    from a perspective ``eye`` (a point) or along an orthographic view ``direction`` (from the eye into the
    scene), both in mesh coordinates: a triangle faces away when (p - eye) . n > 0, which holds for every point
    p of the chunk's sphere and every normal n of its cone when d . a > (|d| + r) sin + r with d = centre - eye
    (a: axis, r: radius).  ``margin`` (a share of |d|) keeps triangles seen almost edge-on, whose facing the
    GPU decides in float32, drawn."""
    c, r, a, sin = cones[:, :3], cones[:, 3], cones[:, 4:7], cones[:, 7]
    if direction is not None:
        d = np.asarray(direction, np.float64)
        d = d / max(float(np.linalg.norm(d)), 1e-300)
        return (a @ d > sin + margin) & (sin < 1.0)
    d = c - np.asarray(eye, np.float64)
    dist = np.linalg.norm(d, axis=1)
    return (np.einsum("ij,ij->i", d, a) > (dist + r) * sin + r + margin * dist) & (sin < 1.0)


def chunk_ranges(keep: np.ndarray, total: int, chunk: int = CONE_TRIANGLES) -> list:
    """``[[first triangle, triangles], ...]`` of the chunks where ``keep`` is true, consecutive ones merged, the
    last one cut at ``total`` triangles."""
    ranges: list = []
    for c in np.flatnonzero(keep):
        first = int(c) * chunk
        count = min(chunk, total - first)
        if ranges and ranges[-1][0] + ranges[-1][1] == first:
            ranges[-1][1] += count
        else:
            ranges.append([first, count])
    return ranges
