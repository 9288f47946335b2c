"""Reference oracle and metrics: exact ray-cast visibility, ray-traced AO, mismatch definitions."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import load_scene

from shadow_addon.core.scene import light_from_placement, light_mask
from shadow_addon.reference import metrics
from shadow_addon.reference.oracle import Oracle

pytestmark = pytest.mark.lts  # also on the LTS releases of the version matrix


@pytest.fixture(scope="module")
def overhead(renderer):
    scene = load_scene("dodecahedron.obj")
    scene.lights = [light_from_placement("sun", scene.center, scene.radius, elev=90, azim=0)]
    view = scene.camera.view(160, 120)
    frame = renderer.render(scene, view, passes=True)
    return scene, view, frame, Oracle(scene)


def test_primary_hits_match_the_gbuffer(overhead):
    scene, view, frame, oracle = overhead
    ph = oracle.primary_hits(view)
    pos = frame.passes["position"]
    both = np.isfinite(ph[..., 0]) & np.isfinite(pos[..., 0])
    assert (np.isfinite(ph[..., 0]) == np.isfinite(pos[..., 0])).mean() > 0.995
    assert np.median(np.linalg.norm(ph[both] - pos[both], axis=-1)) < 1e-4


def test_overhead_sun_shadows_the_footprint(overhead):
    scene, view, frame, oracle = overhead
    pos, nor = frame.passes["position"], frame.passes["normal"]
    vis = oracle.shadow_visibility(pos, nor, scene.lights[0])
    floor = np.isfinite(pos[..., 2]) & (np.abs(pos[..., 2]) < 1e-4)
    r_xy = np.linalg.norm(pos[..., :2], axis=-1)
    # the dodecahedron (circumradius 1 after scaling, inradius ~0.79) hides what is right below it
    under = floor & (r_xy < 0.5)
    far = floor & (r_xy > 1.05)
    # (the contact line, where the mesh's bottom edge touches the floor, may go either way)
    assert under.sum() > 20 and np.nanmean(vis[under]) < 0.01
    assert np.nanmin(vis[far]) == 1.0
    # the top of the mesh is lit
    top = np.isfinite(pos[..., 2]) & (pos[..., 2] > 0.9 * pos[..., 2][np.isfinite(pos[..., 2])].max())
    assert np.nanmin(vis[top]) == 1.0


def test_visibility_respects_point_light_distance(renderer):
    """An occluder behind a point light must not shadow: rays stop at the light."""
    scene = load_scene("dodecahedron.obj")
    top = scene.center + np.array([0, 0, 1.2])  # just above the mesh, pointing up-ish
    from shadow_addon.core.scene import Light

    light = Light("point", top, (0, 0, 1.0))
    pos = np.array([[[0.0, 0.0, 3.0]]])
    nor = np.array([[[0.0, 0.0, -1.0]]])
    vis = Oracle(scene).shadow_visibility(pos, nor, light, mask=np.ones((1, 1), bool))
    assert vis[0, 0] == 1.0


def test_ambient_occlusion_open_floor_and_crease(overhead):
    scene, view, frame, oracle = overhead
    pos, nor = frame.passes["position"], frame.passes["normal"]
    floor = np.isfinite(pos[..., 2]) & (np.abs(pos[..., 2]) < 1e-4)
    r_xy = np.linalg.norm(np.nan_to_num(pos[..., :2]), axis=-1)
    open_px = np.argwhere(floor & (r_xy > 2.0))[:50]
    visible_floor = np.argwhere(floor)
    near_px = visible_floor[np.argsort(r_xy[floor])[:30]]  # tucked under the mesh's overhang
    ao = oracle.ambient_occlusion(pos, nor, radius=0.5, rays=64, pixels=np.concatenate([open_px, near_px]))
    assert np.nanmean(ao[tuple(open_px.T)]) == 1.0
    assert np.nanmean(ao[tuple(near_px.T)]) < 0.8
    # reproducible with the same seed
    again = oracle.ambient_occlusion(pos, nor, radius=0.5, rays=64, pixels=near_px)
    np.testing.assert_array_equal(again[tuple(near_px.T)], ao[tuple(near_px.T)])


def test_light_mask_excludes_backfacing_and_outside_cone():
    from shadow_addon.core.scene import Light

    spot = Light("spot", (0, 0, 2.0), (0, 0, -1.0), spot_angle=np.radians(60))
    pos = np.array([[[0, 0, 0], [0.5, 0, 0], [5, 0, 0], [0, 0, 0]]], float)
    nor = np.array([[[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, -1]]], float)
    assert light_mask(spot, pos, nor).tolist() == [[True, True, False, False]]


def test_shadow_metrics_definitions():
    exact = np.ones((20, 20), np.float32)
    exact[:, :10] = 0.0  # a straight boundary between columns 9 and 10
    est = exact.copy()
    est[:, 9] = 1.0  # wrong on the boundary column: excused in the interior figure
    est[0, 0] = 1.0  # one interior error
    m = metrics.shadow_metrics(est, exact)
    assert m["pixels"] == 400
    assert m["mismatch"] == pytest.approx(21 / 400)
    interior = 400 - 20 * 6  # columns 7..12 are within 2 px of the boundary pixels 9 and 10
    assert m["interior_pixels"] == interior
    assert m["interior_mismatch"] == pytest.approx(1 / interior)


def test_continuous_metrics():
    ref = np.linspace(0, 1, 100).reshape(10, 10)
    m = metrics.continuous_metrics(ref * 0.5 + 0.1, ref)
    assert m["correlation"] == pytest.approx(1.0)
    assert m["mae"] == pytest.approx(np.abs(ref * 0.5 + 0.1 - ref).mean())
