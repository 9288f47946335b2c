"""Soft shadows scored against ray-traced penumbrae (fractional visibility from rays to the light's shape).

The reference is ``Oracle.soft_visibility`` (64 stratified rays per pixel, hashed per pixel),
evaluated on every pixel of the band around the hard shadow's edge (where penumbrae are) and
on a regular quarter of the other pixels (for the overall error).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import load_scene

W, H = 160, 120


def _pixels(hard: np.ndarray, mask: np.ndarray, band: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """(band pixels, regular pixels) as (N, 2) row/col arrays."""
    from shadow_addon.reference.metrics import dilate, shadow_boundary

    near = dilate(shadow_boundary(np.where(mask, hard, np.nan)), band) & mask
    grid = np.zeros_like(mask)
    grid[::2, ::2] = True
    regular = grid & mask
    return np.argwhere(near), np.argwhere(regular)


def _scene(mesh: str, light_spec: str):
    from shadow_addon.cli import parse_light

    scene = load_scene(mesh, n_lights=0)
    scene.lights = [parse_light(light_spec, scene.center, scene.radius)]
    return scene


def _score(renderer, scene, technique, settings):
    from shadow_addon.core.scene import light_mask
    from shadow_addon.reference.metrics import soft_shadow_metrics
    from shadow_addon.reference.oracle import Oracle

    view = scene.camera.view(W, H)
    frame = renderer.render(scene, view, technique, settings, passes=True)
    pos, nor = frame.passes["position"], frame.passes["normal"]
    light = scene.lights[0]
    mask = light_mask(light, pos, nor)
    oracle = Oracle(scene)
    hard = oracle.shadow_visibility(pos, nor, light, mask=mask)
    band, regular = _pixels(hard, mask)
    ref = oracle.soft_visibility(pos, nor, light, rays=64, pixels=np.concatenate([band, regular]), mask=mask)
    est = frame.passes["visibility"][0]
    grid = np.zeros_like(mask)
    grid[regular[:, 0], regular[:, 1]] = True
    overall = soft_shadow_metrics(est, ref, grid)
    near = np.zeros_like(mask)
    near[band[:, 0], band[:, 1]] = True
    penumbra = soft_shadow_metrics(est, ref, near | grid)
    return overall, penumbra, frame


def test_the_reference_of_a_light_without_size_is_the_hard_answer(renderer):
    from shadow_addon.core.scene import light_mask
    from shadow_addon.reference.oracle import Oracle

    scene = _scene("spot.obj", "spot:elev=50:azim=20")
    frame = renderer.render(scene, scene.camera.view(W, H), passes=True)
    pos, nor = frame.passes["position"], frame.passes["normal"]
    mask = light_mask(scene.lights[0], pos, nor)
    oracle = Oracle(scene)
    hard = oracle.shadow_visibility(pos, nor, scene.lights[0], mask=mask)
    soft = oracle.soft_visibility(pos, nor, scene.lights[0], rays=16, mask=mask)
    assert np.array_equal(np.isfinite(hard), np.isfinite(soft)) and np.nanmax(np.abs(hard - soft)) == 0


def test_the_reference_has_penumbrae_that_widen_with_the_light(renderer):
    from shadow_addon.core.scene import light_mask
    from shadow_addon.reference.oracle import Oracle

    widths = []
    for radius in (0.05, 0.25):
        scene = _scene("spot.obj", f"spot:elev=50:azim=20:radius={radius}")
        frame = renderer.render(scene, scene.camera.view(W, H), passes=True)
        pos, nor = frame.passes["position"], frame.passes["normal"]
        mask = light_mask(scene.lights[0], pos, nor)
        oracle = Oracle(scene)
        hard = oracle.shadow_visibility(pos, nor, scene.lights[0], mask=mask)
        band, _ = _pixels(hard, mask)
        soft = oracle.soft_visibility(pos, nor, scene.lights[0], rays=32, pixels=band, mask=mask)
        v = soft[np.isfinite(soft)]
        widths.append(np.mean((v > 0.02) & (v < 0.98)))
        # the same pixel, asked alone, gets the same answer (rays are a hash of the pixel)
        r, c = band[len(band) // 2]
        alone = oracle.soft_visibility(pos, nor, scene.lights[0], rays=32, pixels=np.array([[r, c]]), mask=mask)
        assert alone[r, c] == soft[r, c]
    assert widths[1] > 1.5 * widths[0] > 0


CASES = [
    ("spot.obj", "spot:elev=55:azim=20:radius=0.15"),
    ("stanford-bunny.obj", "point:elev=40:azim=-30:radius=0.2"),
    ("fandisk.obj", "sun:elev=45:azim=60:radius=0.05"),
    ("spot.obj", "area:elev=60:azim=120:size=0.4"),
    ("teapot.obj", "spot:elev=50:azim=200:radius=0.3"),
]


@pytest.mark.slow
@pytest.mark.parametrize("mesh, light", CASES)
def test_pcss_matches_ray_traced_penumbrae(renderer, mesh, light):
    """PCSS (2048 maps): penumbra MAE <= 0.10 and overall MAE <= 0.03; penumbrae neither missing nor doubled."""
    scene = _scene(mesh, light)
    overall, penumbra, _ = _score(renderer, scene, "shadow-map", {"shadow-map": {"filter": "pcss"}})
    assert penumbra["penumbra_pixels"] > 50, penumbra
    assert penumbra["penumbra_mae"] <= 0.10, penumbra
    assert 0.5 < penumbra["penumbra_width_ratio"] < 2.0, penumbra
    assert overall["mae"] <= 0.03, overall


@pytest.mark.slow
@pytest.mark.parametrize("mesh, light", CASES[:4])
def test_soft_shadow_volumes_match_ray_traced_penumbrae(renderer, mesh, light):
    """``--sv-samples 16``: penumbra MAE <= 0.06 and overall MAE <= 0.03 against the reference."""
    scene = _scene(mesh, light)
    overall, penumbra, frame = _score(renderer, scene, "shadow-volume", {"shadow-volume": {"samples": 16}})
    assert frame.info["shadow-volume"]["light_samples"] == [16]
    assert penumbra["penumbra_pixels"] > 50, penumbra
    assert penumbra["penumbra_mae"] <= 0.06, penumbra
    assert overall["mae"] <= 0.03, overall


@pytest.mark.parametrize("radius, hard", [(0.001, True), (0.004, False)])
def test_sub_pixel_penumbrae_are_drawn_hard_and_score_as_well(renderer, radius, hard):
    """``hard_below`` (0.5 pixels by default): a sun whose penumbra is thinner than that on screen casts a hard
    shadow in one pass (lightshape.soft_sample_count), as close to the ray-traced picture as 16 samples (its
    few fractional pixels read 0 or 1: measured overall MAE 0.0004 against 16 samples' 0.0028); a wider one (a
    1.7-pixel bound) keeps its samples."""
    scene = _scene("spot.obj", f"sun:elev=50:azim=20:radius={radius}")
    every = _score(renderer, scene, "shadow-volume", {"shadow-volume": {"samples": 16, "hard_below": 0.0}})
    auto = _score(renderer, scene, "shadow-volume", {"shadow-volume": {"samples": 16}})
    assert every[2].info["shadow-volume"]["light_samples"] == [16]
    assert auto[2].info["shadow-volume"]["light_samples"] == [1 if hard else 16]
    assert auto[0]["mae"] <= every[0]["mae"] + 0.002, (auto[0], every[0])
    if hard:  # truly sub-pixel: a handful of the reference's pixels are fractional at all
        assert auto[1]["penumbra_pixels"] <= 12, auto[1]


@pytest.mark.parametrize("radius, pcf", [(0.001, True), (0.05, False)])
def test_pcss_filters_sub_pixel_penumbrae_with_pcf(renderer, radius, pcf):
    """``pcf_below`` (0.5 pixels): PCSS leaves out the blocker search for a light whose penumbra is thinner than
    that on screen and filters it with PCF (its kernel is wider than the penumbra already), as close to the
    ray-traced picture as the blocker search; a wider penumbra keeps PCSS, the same picture as without it."""
    scene = _scene("spot.obj", f"sun:elev=50:azim=20:radius={radius}")
    search = _score(renderer, scene, "shadow-map", {"shadow-map": {"filter": "pcss", "pcf_below": 0.0}})
    auto = _score(renderer, scene, "shadow-map", {"shadow-map": {"filter": "pcss"}})
    assert search[2].info["shadow-map"]["pcf_lights"] == []
    assert auto[2].info["shadow-map"]["pcf_lights"] == ([0] if pcf else [])
    assert auto[0]["mae"] <= search[0]["mae"] + 0.002, (auto[0], search[0])
    if not pcf:
        np.testing.assert_array_equal(auto[2].passes["visibility"], search[2].passes["visibility"])


def test_one_sample_is_todays_exact_hard_shadow(renderer):
    scene = _scene("spot.obj", "spot:elev=55:azim=20:radius=0.15")
    view = scene.camera.view(W, H)
    a = renderer.render(scene, view, "shadow-volume", passes=True).passes["visibility"]
    b = renderer.render(scene, view, "shadow-volume", {"shadow-volume": {"samples": 1}}, passes=True)
    assert np.array_equal(a, b.passes["visibility"]) and set(np.unique(a)) <= {0.0, 1.0}


@pytest.mark.parametrize("method", ["silhouette", "all-edges"])
def test_packed_sample_counts_resolve_as_one_pass_per_sample(renderer, method):
    """Soft shadow volumes count four light samples into the channels of one target and resolve them together
    (counting.PACK); 7 samples (a full pack and a partial one) give the picture of one pass per sample, and the
    debug counts are the last sample's."""
    from shadow_addon.passes.shadow_volume import counting

    scene = _scene("spot.obj", "spot:elev=55:azim=20:radius=0.6")
    view = scene.camera.view(W, H)
    settings = {"shadow-volume": {"samples": 7, "hard_below": 0.0, "method": method, "debug": True}}
    packed = renderer.render(scene, view, "shadow-volume", settings, passes=True)
    assert packed.info["shadow-volume"]["light_samples"] == [7]
    pack = counting.PACK
    try:
        counting.PACK = 1
        single = renderer.render(scene, view, "shadow-volume", settings, passes=True)
    finally:
        counting.PACK = pack
    a, b = packed.passes["visibility"][0], single.passes["visibility"][0]
    penumbra = (a > 0.01) & (a < 0.99)
    assert penumbra.sum() > 200  # the light's size shows
    np.testing.assert_allclose(a, b, atol=2e-3)  # float16 layers: sums in another order
    assert np.abs(packed.passes["sv_count"]).max() > 0.5  # volumes counted
    np.testing.assert_array_equal(packed.passes["sv_count"], single.passes["sv_count"])
