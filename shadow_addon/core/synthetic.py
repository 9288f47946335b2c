"""Meshes made at run time for benchmarks and scale tests (numpy only, no Python loops per face).

``sphere(n)`` is a cube whose six faces are n x n grids projected onto the unit sphere:
12 n^2 triangles, closed after welding (the grids share their border vertices exactly,
since the same cube point always normalises to the same float).  ``sphere_for(t)``
picks n for about ``t`` triangles, e.g. 1,000,000 -> n = 289 (1,002,252 triangles).
"""

from __future__ import annotations

import numpy as np

from .mesh import TriMesh, weld


def sphere(n: int) -> TriMesh:
    if n < 1:
        raise ValueError(f"sphere resolution must be >= 1, got {n}")
    t = np.linspace(-1.0, 1.0, n + 1)
    u, v = np.meshgrid(t, t, indexing="ij")
    one = np.ones_like(u)
    # (u, v, w) axes of the six faces, each oriented so triangles wind outwards
    faces = [
        np.stack([one, u, v], -1),
        np.stack([-one, v, u], -1),
        np.stack([v, one, u], -1),
        np.stack([u, -one, v], -1),
        np.stack([u, v, one], -1),
        np.stack([v, u, -one], -1),
    ]
    grid = np.stack(faces)  # (6, n+1, n+1, 3)
    pts = grid.reshape(-1, 3)
    pts = pts / np.linalg.norm(pts, axis=1, keepdims=True)
    idx = np.arange(6 * (n + 1) ** 2).reshape(6, n + 1, n + 1)
    a, b = idx[:, :-1, :-1], idx[:, 1:, :-1]
    c, d = idx[:, 1:, 1:], idx[:, :-1, 1:]
    tris = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    positions, triangles = weld(pts, tris)
    mesh = TriMesh(positions, triangles, name=f"sphere{n}", source={"type": "synthetic", "sphere": n})
    # make every face wind outwards (normal . centroid > 0)
    flip = np.einsum("ij,ij->i", mesh.face_normals_raw, positions[triangles].mean(axis=1)) < 0
    if flip.any():
        triangles = triangles.copy()
        triangles[flip] = triangles[flip][:, ::-1]
        mesh = TriMesh(positions, triangles, name=mesh.name, source=mesh.source)
    return mesh


def sphere_for(triangles: int) -> TriMesh:
    """A sphere of about ``triangles`` triangles (at least that many)."""
    n = int(np.ceil(np.sqrt(triangles / 12.0)))
    return sphere(n)
