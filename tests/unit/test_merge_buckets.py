"""The pure-numpy parts of render/merge.py: bucketing by Morton order under a triangle budget, baking
meshes into world space (mirrored ones keep their outside counter-clockwise), which objects merge."""

from __future__ import annotations

import numpy as np
import pytest

from shadow_addon.core.mesh import TriMesh, floor_mesh
from shadow_addon.core.scene import Material, SceneObject
from shadow_addon.core.synthetic import sphere
from shadow_addon.render import merge


def grid_centres(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-18, 18, n), rng.uniform(-18, 18, n), np.full(n, 0.3)])


def test_buckets_cover_every_object_once_within_the_budget():
    centres = grid_centres(2000)
    counts = np.full(2000, 80)
    groups = merge.buckets(centres, counts, budget=20000)
    every = np.concatenate(groups)
    assert np.array_equal(np.sort(every), np.arange(2000))
    assert all(counts[g].sum() <= 20000 for g in groups)
    assert len(groups) <= 2 * int(np.ceil(2000 * 80 / 20000)) + 2  # packed, not one per octree leaf
    # spatially coherent: a bucket spans much less than the scene
    spans = [np.ptp(centres[g, :2], axis=0).max() for g in groups]
    assert np.median(spans) < 0.75 * 36


def test_an_object_over_the_budget_is_alone_and_one_cell_is_cut():
    centres = np.zeros((5, 3))
    groups = merge.buckets(centres, np.array([10, 10, 10, 10, 10]), budget=25)
    assert [len(g) for g in groups] == [2, 2, 1]
    groups = merge.buckets(grid_centres(3), np.array([5, 100, 5]), budget=20)
    assert sorted(len(g) for g in groups) in ([1, 1, 1], [1, 2])
    assert all(len(g) == 1 for g in groups if 1 in g)


def test_a_small_move_keeps_every_other_bucket():
    centres = grid_centres(2000, seed=4)
    counts = np.full(2000, 80)
    before = {tuple(g) for g in merge.buckets(centres, counts, budget=16000)}
    moved = centres.copy()
    moved[123] += (0.01, -0.01, 0.0)
    after = {tuple(g) for g in merge.buckets(moved, counts, budget=16000)}
    changed = before ^ after
    assert len(changed) <= 2  # at most the moved object's bucket, old and new order
    assert all(123 in g for g in changed)


def test_root_cube_is_absolute_and_holds_every_centre():
    origin, size = merge.root_cube(np.array([[0.1, 0.1, 0.1], [0.9, 0.2, 0.3]]))
    assert size == 1.0 and np.array_equal(origin, np.zeros(3))
    for pts in ([[0.9, 0.0, 0.0], [1.1, 0.0, 0.0]], [[-18.0, -17.0, 0.3], [18.0, 17.5, 0.3]]):  # straddling
        pts = np.array(pts)
        origin, size = merge.root_cube(pts)
        assert np.all(origin <= pts.min(0)) and np.all(origin + size > pts.max(0))
        assert size <= 4 * np.ptp(pts, axis=0).max() and np.log2(size) == int(np.log2(size))


def test_morton_codes_interleave_bits():
    assert list(merge.morton_codes(np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [2, 0, 0]]))) == [
        1,
        2,
        4,
        7,
        8,
    ]


def test_bake_transforms_and_keeps_mirrored_outside_counter_clockwise():
    ball = sphere(2)
    m = np.eye(4)
    m[:3, :3] = np.diag([-2.0, 1.0, 0.5])
    m[:3, 3] = (3.0, 0.0, 1.0)
    colours = np.broadcast_to(np.array([0.1, 0.2, 0.3], np.float32), (len(ball.triangles), 3, 3))
    part = {
        "positions": ball.positions,
        "triangles": ball.triangles,
        "normals": ball.corner_normals,
        "matrix": m,
        "colors": colours,
        "material_index": np.zeros(len(ball.triangles), np.int32),
    }
    baked = merge.bake([part, dict(part, matrix=np.eye(4))])
    n_v, n_t = len(ball.positions), len(ball.triangles)
    assert baked["positions"].shape == (2 * n_v, 3) and baked["triangles"].shape == (2 * n_t, 3)
    assert np.allclose(baked["positions"][:n_v], ball.positions @ m[:3, :3].T + m[:3, 3])
    assert baked["triangles"][n_t:].min() == n_v  # the second part's vertices follow the first's
    assert baked["uvs"] is None
    merged = TriMesh(baked["positions"], baked["triangles"])
    centre = np.where(np.arange(2 * n_t)[:, None] < n_t, m[:3, 3], 0.0)
    outward = np.einsum("ij,ij->i", merged.face_normals_raw, baked["positions"][baked["triangles"]].mean(1) - centre)
    assert np.all(outward > 0)  # both outsides face out
    # shading normals: the inverse transpose, pointing out as well
    n = baked["normals"][:n_t].reshape(-1, 3)
    p = baked["positions"][baked["triangles"][:n_t].reshape(-1)] - m[:3, 3]
    assert np.all(np.einsum("ij,ij->i", n, p) > 0)
    assert merged.report.closed
    lin = np.random.default_rng(2).normal(size=(5, 3, 3))
    inv_t, det = merge.inverse_transposes(lin)
    assert np.allclose(inv_t, np.linalg.inv(lin).transpose(0, 2, 1)) and np.allclose(det, np.linalg.det(lin))


def test_what_merges_with_what():
    ball = sphere(1)
    plain = SceneObject(ball, np.eye(4), color=(0.2, 0.3, 0.4))
    assert merge.mergeable(plain)
    assert not merge.mergeable(SceneObject(floor_mesh(4.0), np.eye(4)))
    assert not merge.mergeable(SceneObject(ball, np.eye(4), checker=0.5))
    assert not merge.mergeable(SceneObject(ball, np.eye(4), materials=[Material("g", alpha=0.3, blend="blend")]))
    big = sphere(30)
    assert len(big.triangles) > merge.MAX_OBJECT_TRIANGLES and not merge.mergeable(SceneObject(big, np.eye(4)))
    inst = SceneObject(ball, np.eye(4))
    inst.instances = np.eye(4)[None]
    assert not merge.mergeable(inst)
    red = SceneObject(ball, np.eye(4), materials=[Material("red", (1, 0, 0))])
    assert merge.merge_class(plain, True) == merge.merge_class(red, True)  # colours go into the corners
    assert merge.merge_class(plain, True) != merge.merge_class(plain, False)
    hold = SceneObject(ball, np.eye(4), holdout=True)
    assert merge.merge_class(hold, True) != merge.merge_class(plain, True)


@pytest.mark.parametrize("interpolation", ["Linear", "Closest"])
def test_image_materials_merge_only_when_identical(interpolation):
    from shadow_addon.core.scene import Image

    ball = sphere(1)
    img = Image("i", np.ones((2, 2, 4)), interpolation=interpolation)
    a = SceneObject(ball, np.eye(4), materials=[Material("a", image=img)])
    b = SceneObject(ball, np.eye(4), materials=[Material("a", image=img)])
    c = SceneObject(ball, np.eye(4), materials=[Material("a", (0.5, 0.5, 0.5), image=img)])
    assert merge.merge_class(a, True) == merge.merge_class(b, True) != merge.merge_class(c, True)
