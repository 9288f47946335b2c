"""Batched merges of static geometry (render/merge.py) on the real GPU: a scene of many small objects
renders the same merged and unmerged in every technique, its shadows are as right against the oracle,
an unchanged scene rebuilds no bucket and moving one object rebuilds exactly one."""

from __future__ import annotations

import numpy as np
import pytest

W, H = 320, 240
N = 200
BUDGET = 2000
"""A bucket budget small enough that the scene's 200 objects make several buckets per class."""
TECHNIQUES = ("none", "shadow-map", "shadow-volume", "ssao")


def many_objects(seed: int = 3, n: int = N):
    """``n`` small closed spheres of different colours on a floor (some mirrored, scaled non-uniformly,
    emitting, holdouts, a few open hemispheres, one transparent), a sun and a spot, a framing camera."""
    from shadow_addon.core.mesh import TriMesh, floor_mesh
    from shadow_addon.core.scene import Light, Material, Scene, SceneObject, camera_from_placement
    from shadow_addon.core.synthetic import sphere

    rng = np.random.default_rng(seed)
    ball = sphere(2)
    half = ball.face_normals[:, 2] > 0.0  # the upper half: an open mesh
    cup = TriMesh(ball.positions, ball.triangles[half], name="cup")
    objects = [SceneObject(floor_mesh(12.0), np.eye(4), checker=0.5, name="floor")]
    for i in range(n):
        m = np.eye(4)
        s = rng.uniform(0.15, 0.3)
        m[:3, :3] = np.diag([s * rng.uniform(0.7, 1.3), s, s])
        if i % 7 == 0:
            m[0, :3] *= -1.0  # mirrored
        m[:3, 3] = (rng.uniform(-2.5, 2.5), rng.uniform(-2.5, 2.5), s)
        materials = []
        if i % 11 == 0:
            materials = [
                Material(f"m{i}", rng.uniform(0.1, 0.9, 3), emission=(0.2, 0.1, 0.0) if i % 22 == 0 else (0, 0, 0))
            ]
        mesh = cup if i % 13 == 5 else ball
        obj = SceneObject(mesh, m, color=rng.uniform(0.1, 0.9, 3), materials=materials, name=f"ball{i}")
        obj.holdout = i % 17 == 3
        objects.append(obj)
    glass = Material("glass", (0.2, 0.5, 0.9), alpha=0.4, blend="blend")
    glass_matrix = np.diag([0.5, 0.5, 0.5, 1.0])
    glass_matrix[:3, 3] = (0.0, 0.0, 0.6)
    objects.append(SceneObject(ball, glass_matrix, materials=[glass], name="glass"))
    center = np.array([0.0, 0.0, 0.3])
    lights = [
        Light("sun", center + (3, 2, 6), -np.array([3.0, 2.0, 6.0]), energy=0.8),
        Light("spot", center + (-2, -3, 4), -np.array([-2.0, -3.0, 4.0]), energy=18.0, spot_angle=np.radians(70)),
    ]
    camera = camera_from_placement(center, 3.2, elev=35.0)
    return Scene(objects=objects, lights=lights, camera=camera, center=center, radius=3.2)


@pytest.fixture(autouse=True)
def small_buckets(monkeypatch):
    from shadow_addon.render import merge

    monkeypatch.setattr(merge, "BUCKET_TRIANGLES", BUDGET)


@pytest.fixture
def merge_on(monkeypatch):
    from shadow_addon.render import merge

    monkeypatch.setattr(merge, "ENABLED", True)
    return merge


def render(renderer, scene, technique, enabled):
    from shadow_addon.render import merge

    old = merge.ENABLED
    merge.ENABLED = enabled
    try:
        return renderer.render(scene, scene.camera.view(W, H), technique=technique, passes=True)
    finally:
        merge.ENABLED = old


def test_the_scene_merges_into_a_few_buckets(renderer, merge_on):
    from shadow_addon.render.merge import merge_scene

    scene = many_objects()
    merged = merge_scene(scene, renderer.resources)
    kinds = [o for o in merged.objects if o.mesh.source.get("type") == "merged"]
    assert 6 <= len(kinds) <= 16, [o.name for o in kinds]  # holdouts, open, closed: several buckets each
    assert all(len(o.mesh.triangles) <= BUDGET for o in kinds)
    assert len(merged.objects) < 30
    assert any(o.is_floor for o in merged.objects) and any(o.blended for o in merged.objects)
    assert sum(len(o.mesh.triangles) for o in merged.objects) == sum(len(o.mesh.triangles) for o in scene.objects)
    for o in kinds:
        members = [p for p in scene.objects if p.name in o.mesh.source["objects"]]
        assert len({p.holdout for p in members}) == 1 and o.holdout == members[0].holdout
        assert len({p.mesh.report.closed for p in members}) == 1
        assert o.mesh.report.closed == members[0].mesh.report.closed
        assert "merged objects" in o.name and o.mesh.source["objects"][0] in o.name


@pytest.mark.parametrize("technique", TECHNIQUES)
def test_merged_renders_as_unmerged(renderer, technique):
    scene = many_objects()
    plain = render(renderer, scene, technique, False)
    merged = render(renderer, scene, technique, True)
    hit = np.isfinite(plain.passes["position"][..., 0]) & np.isfinite(merged.passes["position"][..., 0])
    same_surface = hit & (np.linalg.norm(plain.passes["position"] - merged.passes["position"], axis=-1) < 1e-3)
    assert same_surface.mean() > 0.5 and same_surface.sum() >= 0.999 * hit.sum()  # the same surfaces
    diff = np.abs(plain.color[..., :3] - merged.color[..., :3]).max(axis=-1)
    # rasterisation of float32 world positions baked on the CPU vs transformed on the GPU: a few edge pixels
    assert np.mean(diff > 2e-3) < 0.004, np.mean(diff > 2e-3)
    assert np.median(diff[same_surface]) < 1e-4
    assert np.array_equal(plain.color[..., 3] < 0, merged.color[..., 3] < 0) or (
        np.mean((plain.color[..., 3] < 0) != (merged.color[..., 3] < 0)) < 0.002
    )  # holdouts stay holdouts
    albedo = np.abs(plain.passes["albedo"] - merged.passes["albedo"]).max(axis=-1)
    assert np.mean(albedo[same_surface] > 2e-3) < 0.001  # (where two objects touch, either may be in front)
    if technique in ("shadow-map", "shadow-volume"):
        vis = np.abs(plain.passes["visibility"] - merged.passes["visibility"])
        assert np.mean(vis[:, same_surface] > 0.05) < 0.003


@pytest.mark.parametrize("technique", ("shadow-map", "shadow-volume"))
def test_visibility_against_the_oracle_unchanged(renderer, technique):
    from shadow_addon.core.scene import light_mask
    from shadow_addon.reference.metrics import shadow_metrics
    from shadow_addon.reference.oracle import Oracle

    scene = many_objects()
    oracle = Oracle(scene)
    result = {}
    for enabled in (False, True):
        frame = render(renderer, scene, technique, enabled)
        pos, nor = frame.passes["position"], frame.passes["normal"]
        out = []
        for i, light in enumerate(scene.lights):
            mask = light_mask(light, pos, nor, 0.1)
            exact = oracle.shadow_visibility(pos, nor, light, mask=mask)
            out.append(shadow_metrics(frame.passes["visibility"][i], exact, mask))
        result[enabled] = out
    for off, on in zip(result[False], result[True]):
        assert off["shadowed_fraction"] > 0.01, off
        assert abs(on["mismatch"] - off["mismatch"]) <= 0.002, (off, on)
        assert abs(on["interior_mismatch"] - off["interior_mismatch"]) <= 0.001, (off, on)


def test_unchanged_scene_rebuilds_nothing_and_a_move_rebuilds_one_bucket(renderer, merge_on):
    scene = many_objects(seed=5)
    stats = renderer.resources.stats

    def both():
        warnings = []
        for technique in ("shadow-map", "shadow-volume"):
            warnings += render(renderer, scene, technique, True).warnings
        return warnings

    both()
    before, memo = dict(stats), renderer._merge_memo.stats
    made = memo["made"]
    both()
    assert memo["made"] == made  # every object's merge facts kept (core/memo.ObjectMemo)
    assert stats["merge_bucket_built"] == before.get("merge_bucket_built", 0)
    assert stats["gbuffer_batch_built"] == before.get("gbuffer_batch_built", 0)
    assert stats["sv_adjacency_built"] == before.get("sv_adjacency_built", 0)
    moved = next(o for o in scene.objects if o.name == "ball40")
    moved.matrix = moved.matrix.copy()
    moved.matrix[:3, 3] += (0.004, -0.003, 0.0)
    warnings = both()
    assert memo["made"] == made + 1  # the moved object's alone
    assert stats["merge_bucket_built"] == before["merge_bucket_built"] + 1
    assert stats["sv_adjacency_built"] == before["sv_adjacency_built"] + 1
    bucket = next(
        o
        for o in merge_on.merge_scene(scene, renderer.resources).objects
        if "ball40" in o.mesh.source.get("objects", ())
    )
    assert stats["merge_bucket_built"] == before["merge_bucket_built"] + 1  # (that lookup built nothing)
    assert stats["gbuffer_batch_built"] == before["gbuffer_batch_built"] + len(bucket.mesh.material_groups)
    assert not any("inside" in w for w in warnings)


def test_ordinary_scenes_are_not_merged(renderer, merge_on):
    from shadow_addon.render.merge import MIN_OBJECTS, merge_scene

    scene = many_objects(n=MIN_OBJECTS - 1)
    assert merge_scene(scene, renderer.resources) is scene
    from conftest import load_scene

    demo = load_scene("teapot.obj")
    assert merge_scene(demo, renderer.resources) is demo


def test_a_moved_member_redraws_only_its_rectangle_of_each_map(merge_on):
    """Moving one merged object, then removing one, redraws only the rectangle of each shadow map where the changed
    member was or is (passes/shadow_map/draw.py: ``changed_rects``, ``dirty_rect``), not the whole bucket's or the
    whole map: the frames are bit for bit what a fresh renderer draws, and they differ from the frame before."""
    from shadow_addon.render.renderer import Renderer

    scene = many_objects(seed=5)
    with Renderer() as kept:
        first = render(kept, scene, "shadow-map", True)
        tech = kept.technique("shadow-map")

        def changed(edit):
            edit()
            before = dict(tech.counters)
            frame = render(kept, scene, "shadow-map", True)
            assert tech.counters["depth_slots_partial"] > before["depth_slots_partial"], tech.counters
            assert tech.counters["depth_passes"] == before["depth_passes"] + 1
            with Renderer() as fresh:
                np.testing.assert_array_equal(
                    frame.passes["visibility"], render(fresh, scene, "shadow-map", True).passes["visibility"]
                )
            return frame

        inner = sorted(
            (o for o in scene.objects if o.name.startswith("ball")), key=lambda o: np.linalg.norm(o.matrix[:2, 3])
        )
        moved, gone = inner[:2]  # (inside every slot's window: the slots stay)

        def move():
            moved.matrix = moved.matrix.copy()
            moved.matrix[:3, 3] += (0.25, -0.15, 0.0)

        after_move = changed(move)
        assert not np.array_equal(after_move.passes["visibility"], first.passes["visibility"])
        after_removal = changed(lambda: scene.objects.remove(gone))
        assert not np.array_equal(after_removal.passes["visibility"], after_move.passes["visibility"])
