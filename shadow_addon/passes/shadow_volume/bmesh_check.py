"""The shadow volumes' edge incidence built a second way, through Blender's ``bmesh``.

Not on the render path: :func:`.adjacency.build_adjacency` (numpy) is.  This is the independent
reference the tests (``tests/test_shadow_volume.py``) and ``scripts/bench_shadow_volume.py`` hold
it against, kept apart so the planning modules import without Blender.
"""

from __future__ import annotations

import time

import bpy  # noqa: F401  (Blender first: bmesh exists only once it is loaded)
import numpy as np

from ...core.mesh import TriMesh
from .adjacency import caster_mask


def build_adjacency_bmesh(mesh: TriMesh) -> tuple[np.ndarray, np.ndarray, float]:
    """The same edge -> faces incidence through ``bmesh`` (for the benchmark's comparison).

    Returns ``(edge vertex pairs (E, 2), faces per edge (E,), seconds)``; the pairs are
    sorted so the result can be checked against :func:`.adjacency.build_adjacency`.  Faces bmesh
    refuses (a repeated vertex, a duplicate face) are skipped, as the numpy path skips
    degenerate ones.  Edge faces are walked in Python: this is the reference, not the path.
    """
    import bmesh  # after bpy (above): Blender makes it

    start = time.perf_counter()
    bm = bmesh.new()
    try:
        verts = [bm.verts.new(p) for p in mesh.positions.tolist()]
        new_face = bm.faces.new
        for a, b, c in mesh.triangles[caster_mask(mesh)].tolist():
            try:
                new_face((verts[a], verts[b], verts[c]))
            except ValueError:  # duplicate face
                continue
        bm.verts.index_update()
        pairs = np.array([(e.verts[0].index, e.verts[1].index) for e in bm.edges], np.int64).reshape(-1, 2)
        counts = np.array([len(e.link_faces) for e in bm.edges], np.int64)
    finally:
        bm.free()
    pairs.sort(axis=1)
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return pairs[order].astype(np.int32), counts[order], time.perf_counter() - start
