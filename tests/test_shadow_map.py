"""Shadow maps on the real GPU: fidelity against the exact ray-cast oracle, caching, bad input.

Fidelity targets (issue 3): default settings, 2048^2 maps, 640x480, for each light the
mismatch <= 2 % and the interior mismatch <= 0.2 % over ``light_mask(..., 0.1)``; hard
filtering at 4096^2 interior mismatch <= 0.1 %.  Lights are placed with
``light_from_placement`` around the mesh (elevation 15 degrees is the grazing case).
"""

from __future__ import annotations

import argparse

import numpy as np
import pytest
from conftest import asset

from tests.unit.test_shadow_map_plan import open_box

W, H = 640, 480
TARGET_MISMATCH = 0.02
TARGET_INTERIOR = 0.002
TARGET_INTERIOR_HARD_4096 = 0.001

_MESHES: dict = {}


def mesh_of(name):
    from shadow_addon.core.mesh import load_obj

    if name not in _MESHES:
        _MESHES[name] = load_obj(asset(f"{name}.obj"))
    return _MESHES[name]


def scene_with(name, lights_spec, **kw):
    """Scene of mesh ``name`` lit by ``[(type, elev, azim, dist), ...]``."""
    from shadow_addon.core.scene import light_from_placement, normalising_matrix, scene_from_mesh

    mesh, axes = mesh_of(name)
    _, center, radius = normalising_matrix(mesh, axes)
    lights = [light_from_placement(t, center, radius, elev=e, azim=a, dist=d, **kw) for t, e, a, d in lights_spec]
    return scene_from_mesh(mesh, axes, lights=lights)


def render(renderer, scene, settings=None, width=W, height=H):
    view = scene.camera.view(width, height)
    return renderer.render(scene, view, technique="shadow-map", settings={"shadow-map": settings or {}}, passes=True)


def fidelity(scene, frame):
    """Per-light shadow metrics of a frame against the oracle."""
    from shadow_addon.core.scene import light_mask
    from shadow_addon.reference.metrics import shadow_metrics
    from shadow_addon.reference.oracle import Oracle

    oracle = Oracle(scene)
    pos, nor = frame.passes["position"], frame.passes["normal"]
    out = []
    for i, light in enumerate(scene.lights):
        mask = light_mask(light, pos, nor, 0.1)
        exact = oracle.shadow_visibility(pos, nor, light, mask=mask)
        out.append(shadow_metrics(frame.passes["visibility"][i], exact, mask))
    return out


def check_targets(metrics, interior=TARGET_INTERIOR, mismatch=TARGET_MISMATCH):
    for m in metrics:
        assert m["pixels"] > 5000, m  # the light really lights a good part of the image
        assert m["shadowed_fraction"] > 0.005, m  # and there is a shadow to get right
        assert m["interior_mismatch"] <= interior, m
        assert m["mismatch"] <= mismatch, m


# -- fidelity -------------------------------------------------------------------------------------

FAST_CASES = [
    ("fandisk", "sun", 15.0),
    ("stanford-bunny", "spot", 15.0),
    ("suzanne", "point", 15.0),
    ("dodecahedron", "sun", 45.0),
    ("fandisk", "spot", 60.0),
    ("stanford-bunny", "point", 75.0),
]
SWEEP_CASES = [
    (m, t, e)
    for m in ("dodecahedron", "fandisk", "stanford-bunny", "suzanne")
    for t in ("sun", "spot", "point")
    for e in (15.0, 45.0, 75.0)
    if (m, t, e) not in FAST_CASES
]


@pytest.mark.lts
@pytest.mark.parametrize("mesh,light_type,elev", FAST_CASES)
def test_defaults_meet_targets(renderer, mesh, light_type, elev):
    scene = scene_with(mesh, [(light_type, elev, 30.0, 4.0)])
    frame = render(renderer, scene)
    assert frame.settings["shadow-map"]["size"] == 2048
    assert frame.passes["visibility"].shape == (1, H, W)
    check_targets(fidelity(scene, frame))


@pytest.mark.slow
@pytest.mark.parametrize("mesh,light_type,elev", SWEEP_CASES)
def test_defaults_meet_targets_sweep(renderer, mesh, light_type, elev):
    scene = scene_with(mesh, [(light_type, elev, 30.0 + elev, 4.0)])
    check_targets(fidelity(scene, render(renderer, scene)))


@pytest.mark.lts
@pytest.mark.parametrize(
    "mesh,light_type,elev",
    [("fandisk", "sun", 15.0), ("stanford-bunny", "spot", 30.0), ("suzanne", "point", 60.0)],
)
def test_hard_4096_meets_target(renderer, mesh, light_type, elev):
    scene = scene_with(mesh, [(light_type, elev, 30.0, 4.0)])
    frame = render(renderer, scene, {"filter": "hard", "size": 4096, "resolution": "fixed"})
    check_targets(fidelity(scene, frame), interior=TARGET_INTERIOR_HARD_4096)


@pytest.mark.lts
def test_several_lights_each_meet_targets(renderer):
    """Three lights of three types in one frame: one visibility layer each, each on target."""
    scene = scene_with("fandisk", [("sun", 15.0, 0.0, 4.0), ("spot", 45.0, 120.0, 4.0), ("point", 60.0, 240.0, 3.0)])
    frame = render(renderer, scene)
    vis = frame.passes["visibility"]
    assert vis.shape == (3, H, W)
    metrics = fidelity(scene, frame)
    check_targets(metrics)
    # the layers really differ: each light casts its own shadow
    assert np.mean(np.abs(vis[0] - vis[1])) > 0.01 and np.mean(np.abs(vis[1] - vis[2])) > 0.01


@pytest.mark.lts
@pytest.mark.parametrize("filt", ["poisson", "pcss"])
def test_other_filters_meet_targets(renderer, filt):
    scene = scene_with("stanford-bunny", [("sun", 20.0, 30.0, 4.0), ("point", 50.0, 200.0, 4.0)])
    check_targets(fidelity(scene, render(renderer, scene, {"filter": filt})))


def test_zero_bias_shows_acne(renderer):
    """The metric sees acne: without any bias the bunny self-shadows far beyond the target."""
    scene = scene_with("stanford-bunny", [("sun", 15.0, 30.0, 4.0)])
    frame = render(renderer, scene, {"bias_constant": 0.0, "bias_slope": 0.0, "normal_offset": 0.0})
    (m,) = fidelity(scene, frame)
    assert m["interior_mismatch"] > 3 * TARGET_INTERIOR


def test_pcss_softens_with_light_radius(renderer):
    """A larger light gives wider penumbrae: more pixels strictly between 0 and 1."""
    scenes = [scene_with("fandisk", [("spot", 40.0, 30.0, 4.0)], light_radius=r) for r in (0.0, 0.3)]
    partial = []
    for scene in scenes:
        vis = render(renderer, scene, {"filter": "pcss"}).passes["visibility"][0]
        partial.append(int(((vis > 0.02) & (vis < 0.98)).sum()))
    assert partial[1] > 2 * partial[0] + 500, partial


def test_filters_order_by_softness(renderer):
    """hard has the fewest partly lit pixels, a 9x9 PCF more than 5x5."""
    scene = scene_with("fandisk", [("sun", 35.0, 30.0, 4.0)])
    counts = {}
    for name, settings in (("hard", {"filter": "hard"}), ("pcf5", {}), ("pcf9", {"kernel": 9})):
        vis = render(renderer, scene, dict(settings, size=1024, resolution="fixed")).passes["visibility"][0]
        counts[name] = int(((vis > 0.02) & (vis < 0.98)).sum())
    assert counts["hard"] < counts["pcf5"] < counts["pcf9"], counts


def test_cull_front_removes_acne_on_closed_mesh(renderer):
    """With front faces culled the map holds back faces: no acne even without bias (spot is closed)."""
    scene = scene_with("spot", [("sun", 15.0, 30.0, 4.0)])
    zero = {"bias_constant": 0.0, "bias_slope": 0.0, "normal_offset": 0.0}
    (plain,) = fidelity(scene, render(renderer, scene, zero))
    (culled,) = fidelity(scene, render(renderer, scene, dict(zero, cull_front=True)))
    assert plain["interior_mismatch"] > 3 * TARGET_INTERIOR
    assert culled["interior_mismatch"] <= TARGET_INTERIOR
    (default_culled,) = fidelity(scene, render(renderer, scene, {"cull_front": True}))
    assert default_culled["interior_mismatch"] <= TARGET_INTERIOR


# -- light fitting and layers -------------------------------------------------------------------


def test_sun_map_is_fitted_to_the_casters(renderer):
    """The sun's window spans the mesh (about 2 radii), not the 10-radius floor."""
    scene = scene_with("stanford-bunny", [("sun", 30.0, 30.0, 4.0)])
    frame = render(renderer, scene, {"resolution": "fixed"}, width=64, height=48)
    info = frame.info["shadow-map"]
    texel = info["texel_world"][0][0]
    assert texel * 2048 < 2.6 * scene.radius, texel
    assert info["layers"] == 1 and info["layouts"] == ["single"]


def test_spot_map_is_narrowed_to_the_casters(renderer):
    """A 60 degree spot 4 radii away: its window spans the mesh, not the 4.6-radius-wide cone."""
    scene = scene_with("fandisk", [("spot", 45.0, 30.0, 4.0)])
    info = render(renderer, scene, {"resolution": "fixed"}, width=64, height=48).info["shadow-map"]
    light = scene.lights[0]
    dist = float(np.linalg.norm(light.position - scene.center))
    cone_texel = 2.0 * np.tan(light.spot_angle / 2.0) * dist / 2048
    assert info["texel_world"][0][0] < 0.7 * cone_texel, (info["texel_world"], cone_texel)


def test_point_light_uses_only_faces_with_casters(renderer):
    """A point light well outside the mesh sees it through at most three cube faces; inside, all six."""
    from shadow_addon.core.scene import Light

    outside = scene_with("fandisk", [("point", 45.0, 30.0, 4.0)])
    info = render(renderer, outside, width=64, height=48).info["shadow-map"]
    assert info["layouts"] == ["cube"] and 1 <= info["layers"] <= 3
    inside = scene_with("dodecahedron", [])
    inside.lights = [Light("point", inside.center, (0.0, 0.0, -1.0))]
    frame = render(renderer, inside, width=160, height=120)
    assert frame.info["shadow-map"]["layers"] == 6
    vis = frame.passes["visibility"][0]
    floor = np.isfinite(frame.passes["position"][..., 0]) & (np.abs(frame.passes["position"][..., 2]) < 1e-4)
    assert floor.sum() > 1000
    # a light inside a closed mesh lights nothing outside it
    assert np.all(np.isfinite(vis)) and np.mean(vis[floor] >= 0.5) < 0.002
    (m,) = fidelity(inside, frame)
    assert m["interior_mismatch"] <= TARGET_INTERIOR and m["mismatch"] <= TARGET_MISMATCH


def test_per_light_resolution(renderer):
    """``light_sizes`` sets a light's own resolution: half the texels, twice the texel size, same array."""
    scene = scene_with("fandisk", [("sun", 30.0, 30.0, 4.0), ("spot", 45.0, 150.0, 4.0)])
    plain = render(renderer, scene, {"resolution": "fixed"})
    mixed = render(renderer, scene, {"light_sizes": [1024, None], "resolution": "fixed"})
    a, b = plain.info["shadow-map"], mixed.info["shadow-map"]
    assert b["light_sizes"] == [1024, 2048] and b["map_size"] == 2048
    assert b["texel_world"][0][0] == pytest.approx(2.0 * a["texel_world"][0][0], rel=0.02)
    assert b["texel_world"][1][0] == pytest.approx(a["texel_world"][1][0], rel=1e-6)
    np.testing.assert_array_equal(plain.passes["visibility"][1], mixed.passes["visibility"][1])
    assert not np.array_equal(plain.passes["visibility"][0], mixed.passes["visibility"][0])
    check_targets(fidelity(scene, mixed))
    small = render(renderer, scene, {"light_sizes": [512, 1024]}, width=64, height=48)
    assert small.info["shadow-map"]["map_size"] == 1024
    # an odd margin (2048 - 1023) cannot centre the square exactly: lookups must follow its real place
    odd = render(renderer, scene, {"light_sizes": [1023, None], "filter": "hard", "resolution": "fixed"})
    check_targets(fidelity(scene, odd))


# -- caching ----------------------------------------------------------------------------------------


def test_identical_frame_rebuilds_nothing(renderer):
    scene = scene_with("suzanne", [("spot", 40.0, 30.0, 4.0), ("point", 50.0, 150.0, 4.0)])
    render(renderer, scene, width=96, height=72)
    tech = renderer.technique("shadow-map")
    stats = dict(renderer.resources.stats)
    counters = dict(tech.counters)
    frame = render(renderer, scene, width=96, height=72)
    assert dict(renderer.resources.stats) == stats
    assert tech.counters["depth_arrays_built"] == counters["depth_arrays_built"]
    assert tech.counters["visibility_arrays_built"] == counters["visibility_arrays_built"]
    assert tech.counters["depth_passes"] == counters["depth_passes"]  # maps reused, not redrawn
    assert frame.info["shadow-map"]["depth_reused"] is True
    assert "sm_depth" not in frame.timings and "sm_visibility" in frame.timings


def test_unchanged_frame_reuses_the_plan_and_a_change_plans_afresh(renderer):
    """Map sizes, slots and footprints are kept while nothing they depend on changes (passes/shadow_map/memo.py):
    the frame is the same as the first; a moved object, light or view plans again and renders what a fresh
    renderer renders."""
    from shadow_addon.render.renderer import Renderer

    scene = scene_with("suzanne", [("sun", 40.0, 30.0, 4.0), ("spot", 50.0, 150.0, 4.0)])
    first = render(renderer, scene, {"resolution": "screen"}, width=96, height=72)
    tech = renderer.technique("shadow-map")
    c0 = dict(tech.counters)
    again = render(renderer, scene, {"resolution": "screen"}, width=96, height=72)
    assert tech.counters["plans_reused"] == c0["plans_reused"] + 1
    assert tech.counters["plans_made"] == c0["plans_made"]
    np.testing.assert_array_equal(first.passes["visibility"], again.passes["visibility"])
    for k in ("light_sizes", "texel_world", "footprints", "layouts"):
        assert first.info["shadow-map"][k] == again.info["shadow-map"][k], k

    def changed(edit):
        edit()
        made = tech.counters["plans_made"]
        kept = render(renderer, scene, {"resolution": "screen"}, width=96, height=72)
        assert tech.counters["plans_made"] == made + 1
        fresh_renderer = Renderer()
        try:
            fresh = render(fresh_renderer, scene, {"resolution": "screen"}, width=96, height=72)
        finally:
            fresh_renderer.free()
        np.testing.assert_array_equal(kept.passes["visibility"], fresh.passes["visibility"])
        return kept

    obj = next(o for o in scene.objects if not o.is_floor)
    moved_matrix = obj.matrix.copy()
    moved_matrix[0, 3] += 0.4
    moved = changed(lambda: setattr(obj, "matrix", moved_matrix))
    assert not np.array_equal(moved.passes["visibility"], again.passes["visibility"])
    scene.lights[1].position[1] += 0.5  # edited in place: the key holds the last frame's bytes
    changed(lambda: None)


def test_a_moved_caster_redraws_only_the_maps_that_hold_it(renderer):
    """A point light between two casters (a cube face for each): moving one redraws the faces whose frustum
    holds it (before or after), the other keeps its map; the frame is what a fresh renderer draws."""
    import dataclasses

    from shadow_addon.render.renderer import Renderer

    scene = scene_with("suzanne", [("point", 60.0, 30.0, 3.0)])
    obj = next(o for o in scene.objects if not o.is_floor)
    light = scene.lights[0]
    light.position = obj.matrix[:3, 3] + np.array([1.5, 0.0, 1.0]) * scene.radius
    twin = obj.matrix.copy()
    twin[0, 3] += 3.0 * scene.radius  # as far beyond the light on the other side
    scene.objects.append(dataclasses.replace(obj, matrix=twin, name="twin"))
    first = render(renderer, scene, width=96, height=72)
    layers = first.info["shadow-map"]["layers"]
    tech = renderer.technique("shadow-map")
    c0 = dict(tech.counters)
    m = obj.matrix.copy()
    m[1, 3] += 0.1 * scene.radius
    obj.matrix = m
    moved = render(renderer, scene, width=96, height=72)
    reused = tech.counters["depth_slots_reused"] - c0["depth_slots_reused"]
    assert layers >= 2 and 0 < reused < layers, (layers, reused)
    assert tech.counters["depth_passes"] == c0["depth_passes"] + 1
    fresh_renderer = Renderer()
    try:
        fresh = render(fresh_renderer, scene, width=96, height=72)
    finally:
        fresh_renderer.free()
    np.testing.assert_array_equal(moved.passes["visibility"], fresh.passes["visibility"])
    assert not np.array_equal(moved.passes["visibility"], first.passes["visibility"])


def test_views_of_several_sizes_keep_their_arrays(renderer):
    """Two viewports of different sizes drawing in turn rebuild nothing after their first frames."""
    scene = scene_with("suzanne", [("sun", 40.0, 30.0, 4.0)])
    for w, h in ((80, 60), (64, 64)):
        render(renderer, scene, width=w, height=h)
    tech = renderer.technique("shadow-map")
    before = dict(tech.counters)
    for w, h in ((80, 60), (64, 64), (80, 60)):
        assert render(renderer, scene, width=w, height=h).passes["visibility"].shape == (1, h, w)
    assert tech.counters["visibility_arrays_built"] == before["visibility_arrays_built"]
    assert tech.counters["depth_passes"] == before["depth_passes"]


def test_setting_changes_rebuild_only_what_they_affect(renderer):
    scene = scene_with("suzanne", [("spot", 40.0, 30.0, 4.0)])
    first = render(renderer, scene, width=96, height=72)
    tech = renderer.technique("shadow-map")
    c0 = dict(tech.counters)
    # filter and bias only change the visibility pass: the depth maps are reused
    second = render(renderer, scene, {"filter": "poisson", "bias_constant": 2.0}, width=96, height=72)
    assert second.info["shadow-map"]["depth_reused"] is True
    assert tech.counters["depth_passes"] == c0["depth_passes"]
    assert not np.array_equal(first.passes["visibility"], second.passes["visibility"])
    # a moved light redraws the maps into the same array
    scene.lights[0].position = scene.lights[0].position + np.array([0.3, 0.0, 0.0])
    third = render(renderer, scene, width=96, height=72)
    assert third.info["shadow-map"]["depth_reused"] is False
    assert tech.counters["depth_arrays_built"] == c0["depth_arrays_built"]
    # a new size rebuilds the depth array, not the visibility array
    render(renderer, scene, {"size": 1024, "resolution": "fixed"}, width=96, height=72)
    assert tech.counters["depth_arrays_built"] == c0["depth_arrays_built"] + 1
    assert tech.counters["visibility_arrays_built"] == c0["visibility_arrays_built"]


def test_free_releases_and_rerenders(renderer):
    scene = scene_with("dodecahedron", [("sun", 45.0, 30.0, 4.0)])
    before = render(renderer, scene, width=64, height=48).passes["visibility"]
    tech = renderer.technique("shadow-map")
    tech.free()
    assert tech._depth is None and not tech._vis and tech._slot_ubo.ubo is None
    after = render(renderer, scene, width=64, height=48).passes["visibility"]
    np.testing.assert_array_equal(before, after)


# -- settings and command line ----------------------------------------------------------------------


def test_cli_flags_map_to_settings():
    from shadow_addon.render.registry import REGISTRY

    cls = REGISTRY["shadow-map"]
    parser = argparse.ArgumentParser()
    cls.add_arguments(parser)
    args = parser.parse_args(
        "--sm-size 4096 --sm-filter poisson --sm-kernel 7 --sm-bias-constant 0.25 --sm-bias-slope 1.5 "
        "--sm-normal-offset 2 --sm-cull-front".split()
    )
    settings = cls.settings_from_args(args)
    assert settings == {
        "size": 4096,
        "filter": "poisson",
        "kernel": 7,
        "bias_constant": 0.25,
        "bias_slope": 1.5,
        "normal_offset": 2.0,
        "cull_front": True,
    }
    assert cls.settings_from_args(parser.parse_args([])) == {}
    assert cls.resolve(settings)["size"] == 4096


@pytest.mark.parametrize(
    "settings,message",
    [
        ({"size": 100}, "size must be an integer from 512 to 8192"),
        ({"size": 16384}, "size must be an integer from 512 to 8192"),
        ({"filter": "vsm"}, "filter must be one of hard, pcf, poisson, pcss"),
        ({"kernel": 0}, "kernel must be an integer from 1"),
        ({"bias_constant": float("nan")}, "bias_constant must be a finite number"),
        ({"normal_offset": -1.0}, "normal_offset must be between 0 and 100"),
        ({"bogus": 1}, "unknown settings bogus"),
        ({"light_sizes": "big"}, "light_sizes must be a list"),
        ({"light_sizes": [2048, 100]}, "light_sizes entries must be integers from 512 to 8192"),
    ],
)
def test_bad_settings_are_clear_errors(settings, message):
    from shadow_addon.render.registry import REGISTRY

    with pytest.raises(ValueError, match=message) as err:
        REGISTRY["shadow-map"].resolve(settings)
    assert "\n" not in str(err.value)


# -- bad input --------------------------------------------------------------------------------------


def assert_clean(frame):
    assert np.all(np.isfinite(frame.color))
    if "visibility" in frame.passes:
        vis = frame.passes["visibility"]
        assert np.all(np.isfinite(vis)) and vis.min() >= 0.0 and vis.max() <= 1.0


def test_zero_lights_render_ambient_only(renderer):
    scene = scene_with("fandisk", [])
    frame = render(renderer, scene, width=96, height=72)
    assert_clean(frame)
    assert "visibility" not in frame.passes
    assert any("no lights" in w for w in frame.warnings)
    assert frame.info["shadow-map"]["layers"] == 0
    surface = frame.color[..., 3] > 0
    assert surface.any() and frame.color[surface, :3].max() < 0.2  # ambient only


def test_light_at_camera_and_far_away(renderer):
    from shadow_addon.core.scene import Light

    scene = scene_with("fandisk", [])
    cam = scene.camera.position
    scene.lights = [
        Light("point", cam, scene.center - cam, energy=20.0),
        Light("spot", cam, scene.center - cam, energy=20.0),
        Light("sun", cam * 1000.0, -cam),
    ]
    frame = render(renderer, scene, width=160, height=120)
    assert_clean(frame)
    # seen from the light itself nothing visible is in shadow
    for i in range(2):
        vis = frame.passes["visibility"][i]
        surface = np.isfinite(frame.passes["position"][..., 0])
        assert surface.sum() > 1000 and np.mean(vis[surface] > 0.5) > 0.97


@pytest.mark.parametrize("angle", [1e-3, 0.5, 179.0])
def test_degenerate_spot_angles(renderer, angle):
    scene = scene_with("stanford-bunny", [("spot", 45.0, 30.0, 4.0)], angle=angle)
    frame = render(renderer, scene, width=160, height=120)
    assert_clean(frame)
    if angle > 120.0:
        assert frame.info["shadow-map"]["layouts"] == ["cube"]


def test_coincident_light_and_target_is_a_clear_error():
    from shadow_addon.core.scene import Light

    with pytest.raises(ValueError, match="light direction is zero"):
        Light("spot", (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))


def test_light_on_the_surface(renderer):
    """A point light lying on the floor: no NaN, and the floor is lit only where N.L > 0 is possible."""
    from shadow_addon.core.scene import Light

    scene = scene_with("fandisk", [])
    scene.lights = [Light("point", (1.5, 0.0, 0.0), (0.0, 0.0, -1.0), energy=4.0)]
    assert_clean(render(renderer, scene, width=160, height=120))


def test_too_many_layers_is_a_clear_error(renderer):
    from shadow_addon.core.scene import Light

    scene = scene_with("dodecahedron", [])
    # lights inside a closed mesh need all six faces: 22 of them need 132 layers > 128
    scene.lights = [Light("point", scene.center + 0.01 * i, (0.0, 0.0, -1.0)) for i in range(22)]
    with pytest.raises(ValueError, match="shadow-map layers") as err:
        render(renderer, scene, width=32, height=24)
    assert "\n" not in str(err.value)


# -- the one-pass visibility pass and back-face culling (issue 15) -----------------------------------


def _rig_scene(name, n, light_type="spot"):
    from shadow_addon.core.scene import default_rig, scene_from_mesh

    mesh, axes = mesh_of(name)
    scene = scene_from_mesh(mesh, axes, n_lights=n)
    if light_type != "spot":
        scene.lights = default_rig(n, scene.center, scene.radius, type=light_type)
    return scene


def _lit_masks(scene, frame):
    from shadow_addon.core.scene import light_mask

    pos, nor = frame.passes["position"], frame.passes["normal"]
    return [light_mask(light, pos, nor, 0.0) for light in scene.lights]


@pytest.mark.lts
@pytest.mark.parametrize("filt", ["pcf", "hard", "poisson", "pcss"])
def test_one_pass_equals_the_per_light_passes(renderer, filt):
    """Eight lights of three types (two draws of the one-pass shader, their layers copied): every
    layer equals the per-light passes' where the light can light a pixel (gathered PCF against
    per-texel taps, the plane's closed-form gradient against projected tangent points), up to a
    handful of rounding flips, and the pictures match."""
    scene = scene_with(
        "stanford-bunny",
        [("sun", 20.0, 0.0, 4.0), ("spot", 45.0, 60.0, 4.0), ("point", 60.0, 120.0, 3.0), ("spot", 15.0, 180.0, 4.0)]
        + [
            ("point", 40.0, 240.0, 4.0),
            ("sun", 70.0, 300.0, 4.0),
            ("spot", 30.0, 330.0, 3.0),
            ("point", 25.0, 20.0, 5.0),
        ],
    )
    per_light = render(renderer, scene, {"filter": filt, "one_pass": False})
    one_pass = render(renderer, scene, {"filter": filt})
    assert one_pass.passes["visibility"].shape == (8, H, W)
    for i, mask in enumerate(_lit_masks(scene, per_light)):
        a, b = per_light.passes["visibility"][i][mask], one_pass.passes["visibility"][i][mask]
        assert mask.sum() > 5000 and np.mean(a < 0.5) > 0.002, (i, mask.sum())  # lit pixels, and shadows
        diff = np.abs(a - b)
        assert np.mean(diff > 0.02) < 2e-4 and diff.mean() < 1e-4, (i, filt, np.sum(diff > 0.02), diff.mean())
    assert np.mean(np.abs(per_light.color - one_pass.color) > 1e-2) < 1e-4


def test_one_pass_draws_six_lights_per_draw(renderer):
    """Seven lights: a draw of six and a draw of one, each light in its own layer."""
    scene = _rig_scene("fandisk", 7)
    frame = render(renderer, scene, width=160, height=120)
    tech = renderer.technique("shadow-map")
    draws = tech._fused_targets(160, 120, 7)
    assert [(first, count) for first, count, _, _ in draws] == [(0, 6), (6, 1)]
    vis = frame.passes["visibility"]
    assert vis.shape == (7, 120, 160) and all(np.mean(np.abs(vis[i] - vis[i + 1])) > 0.005 for i in range(6))


@pytest.mark.lts
@pytest.mark.parametrize("name", ["stanford-bunny", "teapot", "fandisk", "suzanne"])
def test_depth_culling_stores_the_same_maps(renderer, name):
    """Culling the faces turned away from a light changes no map: equal visibility, bit for bit,
    for spot, point and sun lights around and below the mesh (a light below the floor included)."""
    scene = scene_with(
        name,
        [
            ("spot", 45.0, 30.0, 4.0),
            ("point", 15.0, 200.0, 4.0),
            ("sun", 60.0, 100.0, 4.0),
            ("spot", -20.0, 300.0, 3.0),
        ],
    )
    drawn = render(renderer, scene, {"depth_culling": False, "filter": "hard"})
    culled = render(renderer, scene, {"filter": "hard"})
    np.testing.assert_array_equal(drawn.passes["visibility"], culled.passes["visibility"])
    modes = culled.info["shadow-map"]["face_culling"]
    if name in ("stanford-bunny", "fandisk"):
        assert sum(m == "BACK" for ms in modes for m in ms) >= 3, modes  # it does cull
    if name == "suzanne":
        assert all(m == "NONE" for ms in modes for m in ms), modes  # a non-manifold edge: never culled
    assert all(m == "NONE" for ms in drawn.info["shadow-map"]["face_culling"] for m in ms)


def test_depth_culling_culls_the_default_rig_of_the_bunny(renderer):
    """The benchmark's scenes: every spot and point light of the rig culls the bunny's back faces
    (its holes are on its underside, hidden from lights above the floor)."""
    for light_type in ("spot", "point"):
        scene = _rig_scene("stanford-bunny", 4, light_type)
        info = render(renderer, scene, width=64, height=48).info["shadow-map"]
        assert info["face_culling"] == [["BACK"]] * 4, (light_type, info["face_culling"])


def test_hole_caps():
    from shadow_addon.passes.shadow_map import hole_caps

    assert len(hole_caps(mesh_of("fandisk")[0])) == 0  # closed: nothing to cap
    assert hole_caps(mesh_of("suzanne")[0]) is None  # a non-manifold edge
    caps = hole_caps(mesh_of("stanford-bunny")[0])
    assert caps.shape[1:] == (3, 3) and len(caps) > 100
    box = open_box()
    caps = hole_caps(box)
    # the opening is capped by triangles facing up (outwards), covering the unit square
    normal = np.cross(caps[:, 1] - caps[:, 0], caps[:, 2] - caps[:, 0])
    assert np.all(normal[:, 2] > 0) and np.sum(normal[:, 2]) / 2 == pytest.approx(1.0)
    flipped = type(box)(box.positions, box.triangles[:, ::-1].copy(), name="inside out")
    assert hole_caps(flipped) is None  # faces pointing inwards


@pytest.mark.lts
def test_a_hole_facing_the_light_is_drawn_with_every_face(renderer):
    """An open box lit through its opening: its inner faces turn away from the light, so culling
    them would let the light through the bottom.  The hole check sees the cap and draws the map
    again with every face."""
    from shadow_addon.core.scene import light_from_placement, normalising_matrix, scene_from_mesh

    box, axes = open_box(), np.eye(3)
    _, center, radius = normalising_matrix(box, axes)
    tech = renderer.technique("shadow-map")
    for light_type in ("spot", "sun", "point"):
        light = light_from_placement(light_type, center, radius, elev=60.0, azim=30.0, dist=4.0)
        scene = scene_from_mesh(box, axes, lights=[light])
        before = tech.counters["depth_redrawn"]
        culled = render(renderer, scene, {"filter": "hard"}, width=320, height=240)
        drawn = render(renderer, scene, {"filter": "hard", "depth_culling": False}, width=320, height=240)
        assert tech.counters["depth_redrawn"] == before + 1
        assert culled.info["shadow-map"]["face_culling"] == [["NONE"]]
        np.testing.assert_array_equal(culled.passes["visibility"], drawn.passes["visibility"])
        floor = np.abs(culled.passes["position"][..., 2]) < 1e-4
        assert np.mean(culled.passes["visibility"][0][floor] < 0.5) > 0.02  # the box's shadow is there


def test_cube_faces_skip_the_chunks_outside_them(renderer):
    """A point light's cube faces each see part of the bunny: a face draws only the triangle chunks its
    frustum can hold, together every chunk at least once (the maps are the same: see above)."""
    from shadow_addon.passes import shadow_map

    scene = _rig_scene("stanford-bunny", 1, "point")
    tech = renderer.technique("shadow-map")
    settings = renderer.technique("shadow-map").resolve({})
    _, slots, casters = tech.plan(scene, settings)
    (obj,) = casters[0]
    _, bounds, n_tris = tech._caster_batch(shadow_map.depth_shader(), obj.mesh)
    faces = [s for s in slots[0] if s is not None]
    assert len(faces) >= 2
    drawn = [sum(c for _, c in shadow_map.chunk_ranges(bounds, s.view_proj @ obj.matrix)) for s in faces]
    assert sum(drawn) < 0.8 * len(faces) * n_tris, drawn
    assert sum(drawn) >= n_tris


def test_screen_resolution_follows_the_view(renderer):
    """``resolution`` 'screen': about two texels per pixel of the casters on screen, at most ``size``, at least
    512; explicit ``light_sizes`` entries win; the shadows stay within the fidelity targets."""
    from shadow_addon.passes.shadow_map import SCREEN_TEXELS_PER_PIXEL, screen_map_size

    scene = scene_with("stanford-bunny", [("spot", 45.0, 30.0, 4.0), ("sun", 40.0, 150.0, 4.0)])
    sizes = {}
    for w, h in ((320, 240), (1280, 960), (2560, 1920)):
        info = render(renderer, scene, width=w, height=h).info["shadow-map"]
        sizes[w] = info["light_sizes"]
        view = scene.camera.view(w, h)
        casters = [o for o in scene.objects if not o.is_floor]
        assert info["light_sizes"][0] == screen_map_size(scene, view, casters, 2048)
    assert sizes[320] == [512, 512] and sizes[2560] == [2048, 2048]  # floor and ceiling
    assert 512 < sizes[1280][0] < 2048 and sizes[1280][0] % 256 == 0
    # the rule: the casters' extent on screen times SCREEN_TEXELS_PER_PIXEL, rounded up to 256
    pts = np.concatenate([o.world_positions() for o in scene.objects if not o.is_floor])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    view = scene.camera.view(1280, 960)
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    clip = corners @ (view.proj_matrix @ view.view_matrix).T
    ndc = clip[:, :2] / clip[:, 3:4]
    extent = max((ndc.max(axis=0) - ndc.min(axis=0)) * 0.5 * np.array([1280, 960]))
    assert sizes[1280][0] == int(np.ceil(SCREEN_TEXELS_PER_PIXEL * extent / 256) * 256)
    own = render(renderer, scene, {"light_sizes": [1024, None]}, width=320, height=240).info["shadow-map"]
    assert own["light_sizes"] == [1024, 512]
    frame = render(renderer, scene, width=640, height=480)
    for m in fidelity(scene, frame):
        assert m["mismatch"] <= TARGET_MISMATCH and m["interior_mismatch"] <= TARGET_INTERIOR


@pytest.mark.parametrize("name", ["stanford-bunny", "teapot"])
def test_footprint_scissor_keeps_every_shadow(renderer, name):
    """The one-pass draw runs only inside the lights' shadow footprints: where a light can light a pixel,
    its visibility is the same as without the footprints, and so is the picture; the footprint of a
    light whose shadow covers part of the view is smaller than the view (the test is not vacuous)."""
    from shadow_addon.core.scene import light_mask

    lights = [("spot", 45.0, 30.0, 4.0), ("point", 60.0, 150.0, 3.0), ("sun", 35.0, 260.0, 4.0)]
    scene = scene_with(name, lights)
    on = render(renderer, scene, width=320, height=240)
    off = render(renderer, scene, {"scissor": False}, width=320, height=240)
    rects = on.info["shadow-map"]["footprints"]
    assert off.info["shadow-map"]["footprints"] == [None]
    assert rects[0] is not None and rects[0][2] * rects[0][3] < 320 * 240
    pos, nor = on.passes["position"], on.passes["normal"]
    for i, light in enumerate(scene.lights):
        mask = light_mask(light, pos, nor)
        np.testing.assert_array_equal(on.passes["visibility"][i][mask], off.passes["visibility"][i][mask])
    np.testing.assert_allclose(on.color, off.color, atol=1e-6)


@pytest.mark.parametrize("light_type", ["spot", "point", "sun"])
def test_camera_inside_a_closed_mesh_leaks_no_light(renderer, light_type):
    """Issue 26: seen from inside the closed dodecahedron, the maps' normal offset leaked specks of light
    where the inner faces meet (0.2-0.8 % of the first light's pixels against the oracle; shadow volumes
    0).  A light outside the mesh lights nothing the camera sees: written 0, no mismatch; a light inside
    it still goes through the maps."""
    from shadow_addon.core.scene import CameraSpec, Light
    from shadow_addon.core.view import look_at

    scene = _rig_scene("dodecahedron", 2, light_type)
    c = scene.center
    scene.camera = CameraSpec(look_at(c, c + np.array([0.3, 1.0, -0.2])), near=0.01)
    frame = render(renderer, scene, width=320, height=240)
    metrics = fidelity(scene, frame)
    assert metrics[0]["pixels"] > 5000 and all(m["mismatch"] == 0.0 for m in metrics), metrics
    info = frame.info["shadow-map"]
    assert info["camera_inside"] == scene.objects[0].name and info["dark_lights"] == [0, 1]
    # a light inside the mesh too: looked up as always, and right
    scene.lights = [Light("point", c + np.array([0.0, 0.0, 0.1]) * scene.radius, (0.0, 0.0, -1.0))]
    inner = render(renderer, scene, width=320, height=240)
    assert inner.info["shadow-map"]["dark_lights"] == []
    (m,) = fidelity(scene, inner)
    assert m["pixels"] > 5000 and m["interior_mismatch"] <= TARGET_INTERIOR


def test_camera_inside_a_closed_mesh_with_the_near_plane_cutting_it_is_said(renderer):
    """The eye inside, the near plane through the surface (the camera sees out): not decided, said."""
    from shadow_addon.core.scene import CameraSpec
    from shadow_addon.core.view import look_at

    scene = _rig_scene("dodecahedron", 1)
    obj = scene.objects[0]
    world = obj.world_positions()
    lo, hi = world.min(axis=0), world.max(axis=0)
    eye = (lo + hi) / 2.0
    scene.camera = CameraSpec(look_at(eye, eye + np.array([1.0, 0.0, 0.0])), near=0.6 * float(np.max(hi - lo)))
    frame = render(renderer, scene, width=64, height=48)
    assert frame.info["shadow-map"]["dark_lights"] == []
    assert any("camera is inside the closed mesh" in w for w in frame.warnings), frame.warnings


def test_uniform_blocks_are_declared_once_and_the_glsl_uses_their_names():
    """ShadowBlock and SlotFrameBlock come from one Struct each: std140 sizes as the shaders read them, every
    field name used by the GLSL, and no GLSL file declaring the structs itself."""
    import glob

    from conftest import ROOT

    from shadow_addon.core import gpu_util
    from shadow_addon.passes.shadow_map import iface

    block = iface.SHADOW_BLOCK
    assert block.dtype["slots"].base.itemsize == 112 and block.offset("lights") == 128 * 112
    assert block.dtype.itemsize == 128 * 112 + gpu_util.MAX_LIGHTS * 64 <= 16384  # GL's least limit
    assert iface.SLOT_FRAME_BLOCK.offset("footprint") == 128 * 48
    glsl = "".join(open(f, encoding="utf-8").read() for f in glob.glob(f"{ROOT}/gpu_shaders/shadow_map/*.glsl"))
    for struct in (iface.SLOT_DATA, iface.LIGHT_SLOTS, iface.SHADOW_BLOCK, iface.SLOT_FRAME, iface.SLOT_FRAME_BLOCK):
        assert (
            f"struct {struct.name}" not in glsl
            and f"struct {struct.name} {{" in iface.SHADOW_BLOCK_GLSL + iface.SLOT_FRAME_GLSL
        )
        for field in struct.fields:
            if struct is not iface.SHADOW_BLOCK or field.name != "lights":
                assert f".{field.name}" in glsl, (struct.name, field.name)
