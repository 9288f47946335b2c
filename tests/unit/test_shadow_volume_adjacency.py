"""Shadow volumes' edge adjacency (plain numpy, no Blender): records, walking directions, casters.

The same incidence is checked against Blender's ``bmesh`` and the mesh's own edge report in
``tests/test_shadow_volume.py`` (that needs Blender)."""

from __future__ import annotations

import numpy as np

from shadow_addon.core.mesh import TriMesh
from shadow_addon.passes.shadow_volume.adjacency import build_adjacency, caster_mask


def test_adjacency_directions_and_records():
    # two triangles sharing edge (1, 2) consistently, a third one on it too (non-manifold), one open
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0.5, 0.5, 1.0]], float)
    tris = np.array([[0, 1, 2], [2, 1, 3], [1, 2, 4]], np.int32)
    adj = build_adjacency(TriMesh(pos, tris))
    sel = np.all(adj.record_vertices == [1, 2], axis=1)
    assert sel.sum() == 2  # three faces -> two records
    faces = adj.record_faces[sel]
    dirs = adj.record_dirs[sel]
    got = {int(f): int(d) for f, d in zip(faces.ravel(), dirs.ravel()) if f >= 0}
    assert got == {0: 1, 1: -1, 2: 1}  # face 0 walks 1 -> 2, face 1 walks 2 -> 1, face 2 walks 1 -> 2
    assert adj.nonmanifold_edges == 1 and adj.open_edges == 6


def test_degenerate_and_nan_triangles_are_not_casters():
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0], [np.nan, 0, 0]], float)
    tris = np.array([[0, 1, 2], [0, 0, 1], [0, 1, 3], [0, 1, 4]], np.int32)
    mesh = TriMesh(pos, tris)
    assert caster_mask(mesh).tolist() == [True, False, False, False]
    adj = build_adjacency(mesh)
    assert adj.dropped_faces == 3 and adj.records == 3 and np.all(np.isfinite(adj.planes))
