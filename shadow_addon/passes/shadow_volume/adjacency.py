"""Edge/face adjacency of a welded mesh for shadow volumes, built vectorised in numpy.

Shadow volumes here treat every triangle as its own occluder: triangle ``t``'s volume is
the triangle (near cap), its projection to infinity (far cap) and one quad per edge
extruded away from the light, all oriented outwards.  The count of volumes that contain a
point is then exactly the number of triangles between it and the light, on any mesh:
closed, open (edges with one face) or non-manifold (edges with three or more faces).
Quads on a shared edge mostly cancel, so an edge is drawn once with a *multiplicity*

    m(e) = sum over the faces t of e of  d(t, e) * s(t)

where ``d = +1`` if ``t`` walks the edge from its lower to its higher vertex index and
``-1`` otherwise, and ``s(t)`` is +1/-1/0 as ``t`` faces the light / faces away / holds
the light in its plane.  ``d`` is fixed by the mesh and computed here once; ``s`` depends
on the light and is evaluated per frame (in numpy by :mod:`.planning`, or on the GPU) from the
face planes built here.

An edge is stored as one or more *records* of at most two faces (an edge with three faces
becomes two records drawn at the same place; additive counting sums their multiplicities).
Degenerate triangles (a repeated vertex or zero area) and triangles with a non-finite
vertex are left out: their shadow has no area, and leaving them out of every edge keeps
each remaining triangle's volume closed.

Plain numpy: nothing here imports Blender (``tests/unit/test_shadow_volume_planning.py``).
The same incidence through Blender's ``bmesh``, for the tests' and the benchmark's comparison,
is :func:`.bmesh_check.build_adjacency_bmesh`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ...core.mesh import TriMesh

MAX_INDEX = 1 << 24
"""Vertex, face and record indices travel to the GPU in float32 textures: exact below 2^24."""


@dataclass(eq=False)
class Adjacency:
    """Per-edge records and per-face planes of one mesh (raw mesh coordinates)."""

    record_vertices: np.ndarray  # (R, 2) int32: lower and higher vertex index of the edge
    record_faces: np.ndarray  # (R, 2) int32: face index or -1 for an empty slot
    record_dirs: np.ndarray  # (R, 2) int8: d(t, e) = +1 / -1, 0 for an empty slot
    caster_faces: np.ndarray  # (C,) int32: triangles that cast (not degenerate, finite)
    planes: np.ndarray  # (T, 4) float64: unit normal and offset (n . x = d), zero for non-casters
    edges: int  # unique edges among casters
    open_edges: int  # edges with one caster face
    nonmanifold_edges: int  # edges with three or more caster faces
    dropped_faces: int  # degenerate or non-finite triangles left out
    seconds: float  # build time

    @property
    def records(self) -> int:
        return len(self.record_vertices)

    def as_dict(self) -> dict:
        return {
            "records": int(self.records),
            "caster_triangles": int(len(self.caster_faces)),
            "edges": int(self.edges),
            "open_edges": int(self.open_edges),
            "nonmanifold_edges": int(self.nonmanifold_edges),
            "dropped_triangles": int(self.dropped_faces),
            "build_ms": round(self.seconds * 1000.0, 3),
        }


def caster_mask(mesh: TriMesh) -> np.ndarray:
    """Triangles that cast: finite vertices, no repeated vertex, non-zero area."""
    t = mesh.triangles
    if len(t) == 0:
        return np.zeros(0, bool)
    finite = np.all(np.isfinite(mesh.positions), axis=1)
    ok = finite[t].all(axis=1)
    p = np.where(finite[:, None], mesh.positions, 0.0)[t]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area2 = np.linalg.norm(n, axis=1)
    lo, hi = (p[ok].reshape(-1, 3).min(axis=0), p[ok].reshape(-1, 3).max(axis=0)) if ok.any() else (0.0, 1.0)
    scale2 = float(np.sum((np.asarray(hi) - np.asarray(lo)) ** 2)) or 1.0
    repeated = (t[:, 0] == t[:, 1]) | (t[:, 1] == t[:, 2]) | (t[:, 2] == t[:, 0])
    return ok & ~repeated & (area2 > 1e-12 * scale2)


def face_planes(mesh: TriMesh, casters: np.ndarray) -> np.ndarray:
    """(T, 4) float64 planes ``(n, d)`` with ``n . x = d`` on the triangle, unit ``n`` by winding.

    ``d`` is taken at the centroid (the best-conditioned point of the triangle); rows of
    non-casters are zero, which the GPU reads as "in the plane": they never cast.
    """
    planes = np.zeros((len(mesh.triangles), 4))
    if not casters.any():
        return planes
    p = mesh.positions[mesh.triangles[casters]]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    planes[casters, :3] = n
    planes[casters, 3] = np.einsum("ij,ij->i", n, p.mean(axis=1))
    return planes


def build_adjacency(mesh: TriMesh) -> Adjacency:
    """Edge records of ``mesh`` (see the module docstring): one sort of 64-bit edge keys.

    Corner ``3t+k`` is the edge from vertex k to vertex k+1 of triangle t.  Keys
    ``lo * V + hi`` sort corners by edge; runs of equal keys are an edge's faces, split
    into records of two.  Cost: O(T log T), no Python loop over triangles.
    """
    start = time.perf_counter()
    tris = mesh.triangles
    n_vertices = len(mesh.positions)
    if len(tris) >= MAX_INDEX or n_vertices >= MAX_INDEX:
        raise ValueError(
            f"{mesh.name}: {len(tris)} triangles / {n_vertices} vertices: shadow volumes support fewer than "
            f"{MAX_INDEX} of each"
        )
    casters = caster_mask(mesh)
    caster_faces = np.flatnonzero(casters).astype(np.int32)
    t = tris[caster_faces].astype(np.int64)
    a = t.reshape(-1)
    b = np.roll(t, -1, axis=1).reshape(-1)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    keys = lo * np.int64(max(n_vertices, 1)) + hi
    order = np.argsort(keys, kind="stable")
    keys = keys[order]
    face = np.repeat(caster_faces, 3)[order]
    direction = np.where(a[order] == lo[order], 1, -1).astype(np.int8)
    n = len(keys)
    if n == 0:
        empty2 = np.zeros((0, 2), np.int32)
        return Adjacency(
            empty2, empty2, np.zeros((0, 2), np.int8), caster_faces, face_planes(mesh, casters), 0, 0, 0,
            int(len(tris) - len(caster_faces)), time.perf_counter() - start,
        )  # fmt: skip
    first = np.empty(n, bool)
    first[0] = True
    np.not_equal(keys[1:], keys[:-1], out=first[1:])
    starts = np.flatnonzero(first)
    group_len = np.diff(np.append(starts, n))
    rank = np.arange(n) - np.repeat(starts, group_len)
    per_group = (group_len + 1) // 2
    offsets = np.cumsum(per_group) - per_group
    record = np.repeat(offsets, group_len) + rank // 2
    slot = rank & 1
    n_records = int(per_group.sum())
    record_faces = np.full((n_records, 2), -1, np.int32)
    record_dirs = np.zeros((n_records, 2), np.int8)
    record_faces[record, slot] = face
    record_dirs[record, slot] = direction
    edge_keys = keys[starts]
    verts = np.stack([edge_keys // max(n_vertices, 1), edge_keys % max(n_vertices, 1)], axis=1).astype(np.int32)
    record_vertices = np.repeat(verts, per_group, axis=0)
    return Adjacency(
        record_vertices=record_vertices,
        record_faces=record_faces,
        record_dirs=record_dirs,
        caster_faces=caster_faces,
        planes=face_planes(mesh, casters),
        edges=int(len(starts)),
        open_edges=int(np.count_nonzero(group_len == 1)),
        nonmanifold_edges=int(np.count_nonzero(group_len > 2)),
        dropped_faces=int(len(tris) - len(caster_faces)),
        seconds=time.perf_counter() - start,
    )
