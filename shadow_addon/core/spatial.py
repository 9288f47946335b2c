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


def unit_normals(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(unit normals (T, 3), has area (T,))`` of the triangles ``corners`` (T, 3, 3): their winding's normal,
    zero for a triangle without area."""
    n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(n, axis=1)
    area = length > 0.0
    return np.where(area[:, None], n / np.where(area, length, 1.0)[:, None], 0.0), area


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
    unit, area = unit_normals(corners)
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


# -- direction bins: instanced draws without the triangles that face away from every instance of a bin ------------

BIN_CELLS = 4
"""Cells per side of each face of the cube of directions: ``6 * BIN_CELLS**2`` bins (96)."""
BIN_FAR = 16.0
"""An instance is drawn by its bin only when the eye is at least this many of its mesh's bounding radii from the
mesh's centre (in mesh coordinates); nearer ones draw every triangle."""


def direction_bins(dirs: np.ndarray, cells: int = BIN_CELLS) -> np.ndarray:
    """(N,) the bin of each direction (N, 3), not necessarily unit: the cube face its largest component picks, then
    the cell of the other two over it."""
    d = np.asarray(dirs, np.float64)
    a = np.abs(d)
    axis = np.argmax(a, axis=1)
    rows = np.arange(len(d))
    major = np.maximum(a[rows, axis], 1e-300)
    neg = d[rows, axis] < 0
    u = d[rows, (axis + 1) % 3] / major
    v = d[rows, (axis + 2) % 3] / major
    iu = np.clip(((u + 1.0) * 0.5 * cells).astype(np.int64), 0, cells - 1)
    iv = np.clip(((v + 1.0) * 0.5 * cells).astype(np.int64), 0, cells - 1)
    return ((axis * 2 + neg) * cells + iu) * cells + iv


def bin_cones(cells: int = BIN_CELLS) -> tuple[np.ndarray, np.ndarray]:
    """``(axes (B, 3), half_angles (B,))``: each bin's central direction and the largest angle from it to a direction
    of the bin (its cell's corners on the cube face, the widest points of a convex cell)."""
    b = np.arange(6 * cells * cells)
    iv, iu, face = b % cells, (b // cells) % cells, b // (cells * cells)
    axis, neg = face // 2, face % 2 == 1

    def direction(u, v):
        out = np.zeros((len(b), 3))
        out[np.arange(len(b)), axis] = np.where(neg, -1.0, 1.0)
        out[np.arange(len(b)), (axis + 1) % 3] = u
        out[np.arange(len(b)), (axis + 2) % 3] = v
        return out / np.linalg.norm(out, axis=1, keepdims=True)

    step = 2.0 / cells
    lo_u, lo_v = -1.0 + iu * step, -1.0 + iv * step
    axes = direction(lo_u + step / 2, lo_v + step / 2)
    corners = [direction(lo_u + du, lo_v + dv) for du in (0.0, step) for dv in (0.0, step)]
    cos = np.min([np.einsum("bc,bc->b", axes, c) for c in corners], axis=0)
    return axes, np.arccos(np.clip(cos, -1.0, 1.0)) + 1e-6


def bin_triangles(corners: np.ndarray, far: float = BIN_FAR, cells: int = BIN_CELLS) -> np.ndarray:
    """(B, T) bool: the triangles (corners (T, 3, 3), mesh coordinates) that may face an eye of each bin.

    An eye whose direction from the mesh's centre ``c`` is ``u`` (in bin ``b``: within ``half_angle[b]`` of its axis)
    at a distance ``D`` of at least ``far`` bounding radii ``r`` sees a triangle of normal ``n`` from behind wherever
    ``(c + D u - p) . n < 0`` for every point ``p`` of it; that holds when ``D (u . n) + r < 0``, so whenever the angle
    between ``n`` and the axis exceeds 90 degrees + the half angle + ``asin(1 / far)``: such a triangle is left out
    of the bin (the GPU, culling back faces, would drop it anyway).  A triangle with no area is always kept."""
    unit, area = unit_normals(np.asarray(corners, np.float64))
    axes, half = bin_cones(cells)
    limit = np.pi / 2 + half + np.arcsin(1.0 / far) + 1e-6
    angle = np.arccos(np.clip(axes @ unit.T, -1.0, 1.0))  # (B, T)
    return (angle <= limit[:, None]) | ~area[None, :]
