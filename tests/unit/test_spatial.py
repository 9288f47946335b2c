"""Normal cones of triangle chunks (core/spatial.py): a chunk said to face away from an eye has no triangle that
faces it, from any eye, perspective or orthographic (what lets the G-buffer leave the chunk out)."""

from __future__ import annotations

import numpy as np

from shadow_addon.core import spatial
from shadow_addon.core.synthetic import sphere_for


def _chunks(mesh, chunk):
    order = spatial.morton_order(mesh.positions[mesh.triangles].mean(axis=1))
    corners = mesh.positions[mesh.triangles[order]]
    return corners, spatial.chunk_cones(corners, chunk)


def _faces_away(corners, eye=None, direction=None):
    """Per triangle, whether it faces away at every corner: (p - eye) . n > 0 (or direction . n > 0)."""
    n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    if direction is not None:
        return n @ direction > 0.0
    return np.all(np.einsum("tkj,tj->tk", corners - eye, n) > 0.0, axis=1)


def test_morton_order_is_a_permutation_that_keeps_neighbours_together():
    mesh = sphere_for(20_000)
    centroids = mesh.positions[mesh.triangles].mean(axis=1)
    order = spatial.morton_order(centroids)
    assert sorted(order.tolist()) == list(range(len(centroids)))
    steps = np.linalg.norm(np.diff(centroids[order], axis=0), axis=1)
    random = np.random.default_rng(1).permutation(len(centroids))
    shuffled = np.linalg.norm(np.diff(centroids[random], axis=0), axis=1)
    assert np.median(steps) < 0.2 * np.median(shuffled)


def test_chunks_said_to_face_away_have_no_triangle_facing_the_eye():
    mesh = sphere_for(20_000)
    rng = np.random.default_rng(7)
    for chunk in (64, 512, 2048):
        corners, cones = _chunks(mesh, chunk)
        assert len(cones) == -(-len(corners) // chunk)
        culled_any = 0
        for _ in range(40):
            v = rng.normal(size=3)
            v /= np.linalg.norm(v)
            for eye, direction in ((v * rng.uniform(1.05, 30.0), None), (None, -v)):
                away = spatial.back_facing(cones, eye, direction)
                culled_any += int(away.sum())
                for c in np.flatnonzero(away):
                    tri = corners[c * chunk : (c + 1) * chunk]
                    assert _faces_away(tri, eye, direction).all(), (chunk, c)
        assert culled_any > 0  # (the test could not pass by culling nothing)


def test_far_eyes_leave_out_about_half_of_a_finely_chunked_sphere():
    corners, cones = _chunks(sphere_for(200_000), 256)
    away = spatial.back_facing(cones, eye=np.array([0.0, -50.0, 0.0]))
    assert 0.3 < away.mean() < 0.5


def test_degenerate_and_open_chunks_are_never_left_out():
    flat = np.zeros((10, 3, 3))  # zero area: no normal
    fan = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 0], [0, 1, 0], [1, 0, 0]]], float)  # both sides
    for corners in (flat, fan):
        cones = spatial.chunk_cones(corners, 16)
        assert cones[0, 7] == spatial.NEVER
        assert not spatial.back_facing(cones, eye=np.array([0.3, 0.3, -5.0])).any()
        assert not spatial.back_facing(cones, direction=np.array([0.0, 0.0, 1.0])).any()


def test_chunk_ranges_merge_neighbours_and_cut_the_last():
    keep = np.array([True, True, False, True, True])
    assert spatial.chunk_ranges(keep, 4 * 100 + 30, 100) == [[0, 200], [300, 130]]
    assert spatial.chunk_ranges(np.zeros(3, bool), 300, 100) == []


def test_a_bin_leaves_out_only_triangles_every_eye_of_it_sees_from_behind():
    """Eyes of every bin, at ``BIN_FAR`` bounding radii or more (in mesh coordinates): each triangle a bin leaves
    out is seen from behind (all its corners behind its plane), and the bins do leave out about a third."""
    from shadow_addon.core.synthetic import sphere_for

    mesh = sphere_for(2000)
    corners = mesh.positions[mesh.triangles]
    keep = spatial.bin_triangles(corners)
    lo, hi = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
    c = (lo + hi) / 2
    r = np.linalg.norm(mesh.positions - c, axis=1).max()
    n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    rng = np.random.default_rng(2)
    dirs = rng.normal(size=(3000, 3))
    bins = spatial.direction_bins(dirs)
    assert set(bins.tolist()) == set(range(6 * spatial.BIN_CELLS**2))
    far = r * spatial.BIN_FAR * rng.uniform(1.0, 3.0, (3000, 1))
    eyes = c + dirs / np.linalg.norm(dirs, axis=1, keepdims=True) * far
    for eye, b in zip(eyes, bins):
        away = ~keep[b]
        side = np.einsum("tkc,tc->tk", eye - corners[away], n[away])
        assert np.all(side < 0)
    assert 0.25 < 1.0 - keep.mean() < 0.5
