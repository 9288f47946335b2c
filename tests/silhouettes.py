"""An independent silhouette counter for the shadow-volume tests (the unit tier's planning checks and the
GPU tier's quad counts): plain numpy, no bpy, computed another way than the planning code (winding
normals and ``np.unique`` edges rather than the adjacency's records)."""

from __future__ import annotations

import numpy as np

from shadow_addon.passes.shadow_volume import planning


def independent_multiplicities(mesh, light_obj, front: bool) -> tuple[dict, np.ndarray, float]:
    """(unique edge (lo, hi) -> m, s per face, smallest |side| / tolerance) from the triangles alone:
    winding normals, the side of the light at each centroid, m = sum over the edge's faces of d * s."""
    p = mesh.positions[mesh.triangles]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    if light_obj[3] == 0.0:
        side = n @ light_obj[:3]
        tol = planning.PLANE_TOLERANCE
    else:
        side = np.einsum("ij,ij->i", n, light_obj[:3] - p.mean(axis=1))
        size = np.linalg.norm(mesh.positions.max(axis=0) - mesh.positions.min(axis=0))
        tol = planning.PLANE_TOLERANCE * (np.linalg.norm(light_obj[:3]) + size)
    s = np.sign(side).astype(int)
    if front:
        s = np.maximum(s, 0)
    t = mesh.triangles
    a, b = t.reshape(-1), np.roll(t, -1, axis=1).reshape(-1)
    d = np.where(a < b, 1, -1)
    pairs = np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1)
    edges, edge = np.unique(pairs, axis=0, return_inverse=True)
    m = np.bincount(edge.reshape(-1), weights=d * np.repeat(s, 3)).astype(int)
    return {tuple(e): int(k) for e, k in zip(edges.tolist(), m)}, s, float(np.abs(side).min() / tol)
