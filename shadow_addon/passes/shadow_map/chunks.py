"""Spatial chunks of a caster's triangles (plain numpy): a slot's depth pass draws only the chunks its
frustum can hold.

The triangles are sorted by the Morton code of their centroid's cell on a :data:`CHUNK_GRID`
grid (nearby cells, nearby chunks), cut into chunks of :data:`CHUNK_TRIANGLES`, and each chunk
keeps its bounding box; :func:`chunk_ranges` keeps the chunks not wholly outside a clip volume.
Skipping a chunk outside the frustum changes no depth the slot stores.
"""

from __future__ import annotations

import numpy as np

from ...core.spatial import morton_codes

CHUNK_TRIANGLES = 1024
"""Triangles per chunk of a caster batch: a slot draws the chunks whose bounds its frustum can hold."""
CHUNK_GRID = 32
"""Cells along each axis of the grid whose Morton order sorts the triangles before chunking (a power of 2)."""


def chunk_ranges(bounds: np.ndarray, mvp: np.ndarray) -> list:
    """``[(first triangle, triangles), ...]`` of the chunks whose box (mesh coordinates) is not
    wholly outside one plane of the clip volume of ``mvp`` (consecutive chunks merged)."""
    lo, hi = bounds[:, 0], bounds[:, 1]
    corners = np.stack(
        [
            np.stack([(hi if i & 1 else lo)[:, 0], (hi if i & 2 else lo)[:, 1], (hi if i & 4 else lo)[:, 2]], axis=1)
            for i in range(8)
        ],
        axis=1,
    )  # (C, 8, 3)
    clip = corners @ mvp[:3, :3].T + mvp[:3, 3]  # x, y, z
    w = corners @ mvp[3, :3] + mvp[3, 3]
    outside = np.zeros(len(bounds), bool)
    for axis in range(3):
        outside |= np.all(clip[..., axis] > w, axis=1) | np.all(clip[..., axis] < -w, axis=1)
    ranges = []
    for c in np.flatnonzero(~outside):
        if ranges and ranges[-1][0] + ranges[-1][1] == c * CHUNK_TRIANGLES:
            ranges[-1][1] += CHUNK_TRIANGLES
        else:
            ranges.append([c * CHUNK_TRIANGLES, CHUNK_TRIANGLES])
    return ranges


def morton_chunks(mesh) -> tuple[np.ndarray, np.ndarray]:
    """``(triangles, bounds)``: the mesh's triangles in Morton order of their cells, and the box of
    each chunk of :data:`CHUNK_TRIANGLES` of them, ``(C, 2, 3)`` (min, max) in mesh coordinates."""
    tris = np.asarray(mesh.triangles)
    corners = mesh.positions[tris]  # (T, 3, 3)
    lo, hi = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
    cells = np.clip(
        ((corners.mean(axis=1) - lo) / np.maximum(hi - lo, 1e-12) * CHUNK_GRID).astype(np.int64),
        0,
        CHUNK_GRID - 1,
    )
    code = morton_codes(cells, int(CHUNK_GRID).bit_length() - 1)  # Morton order: nearby cells, nearby chunks
    order = np.argsort(code, kind="stable")
    tris, corners = tris[order], corners[order]
    starts = np.arange(0, len(tris), CHUNK_TRIANGLES)
    bounds = np.stack(
        [np.minimum.reduceat(corners.min(axis=1), starts), np.maximum.reduceat(corners.max(axis=1), starts)],
        axis=1,
    )
    return tris, bounds
