"""Shadow volumes of instanced objects on the real GPU (``passes/shadow_volume/instanced.py``): an instanced
scene's visibility equals the one of its instances cast one by one (per-object silhouettes), pixel for pixel,
for z-pass, z-fail and mixed countings and sun, spot and point lights; it is as close to the ray-cast oracle;
a camera-only redraw plans nothing and uploads nothing."""

from __future__ import annotations

import numpy as np
import pytest
from test_instancing import H, W, _instanced_scene, _mismatch

TECH = "shadow-volume"


def _scene(types, camera=None):
    from shadow_addon.core.scene import camera_from_placement, light_from_placement

    scene = _instanced_scene()
    scene.lights = [
        light_from_placement(t, scene.center, scene.radius, elev=40 + 10 * k, azim=30 + 100 * k)
        for k, t in enumerate(types)
    ]
    if camera == "low":  # on the floor among the instances: some of their volumes reach the near plane
        pos = np.array([0.21, 0.23, 0.06])
        scene.camera = camera_from_placement(scene.center, scene.radius, pos=pos, target=(3.0, 2.0, 0.3), fov=60.0)
    return scene


def _render(scene, min_count, monkeypatch, renderer=None, one_by_one=False, **settings):
    """A fresh renderer's frame (or ``renderer``'s); ``one_by_one``: the G-buffer instanced as usual, the
    volumes cast one object per instance (the per-object path)."""
    from shadow_addon.core.instances import expand_instances
    from shadow_addon.passes.shadow_volume import technique
    from shadow_addon.render import instancing, merge

    monkeypatch.setattr(instancing, "MIN_INSTANCES", min_count)
    monkeypatch.setattr(merge, "ENABLED", False)
    with monkeypatch.context() as m:
        if one_by_one:
            m.setattr(technique, "_frame_scene", lambda scene, silhouette: expand_instances(scene))
        return _frame(scene, renderer, settings)


def _frame(scene, renderer, settings):
    from shadow_addon.render.renderer import Renderer

    r = renderer or Renderer()
    try:
        return r.render(scene, scene.camera.view(W, H), TECH, passes=True, settings={TECH: settings})
    finally:
        if renderer is None:
            r.free()


def _assert_same_where_lit(scene, a, b):
    """The visibility passes are equal wherever each light lights anything (inside a spot's cone, whatever the
    normal): an instance out of a spot's reach is culled, and a culled instance may still be drawn inside a run of
    its neighbours' quads (``instanced.quad_runs``), which darkens only points the spot does not light."""
    from shadow_addon.core.scene import light_mask

    assert np.any(a.passes["visibility"] != 1.0)
    for i, light in enumerate(scene.lights):
        reach = light_mask(light, a.passes["position"], a.passes["normal"], min_ndotl=-2.0)
        np.testing.assert_array_equal(a.passes["visibility"][i][reach], b.passes["visibility"][i][reach])


@pytest.mark.parametrize("camera", [None, "low"])
@pytest.mark.parametrize("counting", ["auto", "z-fail"])
@pytest.mark.parametrize("types", [("sun", "spot"), ("point",)])
def test_instanced_volumes_equal_the_instances_cast_one_by_one(gpu_ready, types, counting, camera, monkeypatch):
    from shadow_addon.reference.oracle import Oracle

    scene = _scene(types, camera)
    single = _render(scene, 8, monkeypatch, one_by_one=True, counting=counting)
    inst = _render(scene, 8, monkeypatch, counting=counting)
    a, b = single.info[TECH], inst.info[TECH]
    assert a["draw_calls_per_light"][0] >= 400 and b["draw_calls_per_light"][0] <= 8  # really instanced
    assert a["counting_per_light"] == b["counting_per_light"]
    if counting == "z-fail":
        assert set(b["counting_per_light"]) == {"z-fail"}
    elif camera == "low":
        assert "mixed" in b["counting_per_light"]
    else:
        assert set(b["counting_per_light"]) == {"z-pass"}
    # the instanced light space is planned for every instance; one by one, a caster out of the spot's cone is
    # not planned at all (planning.out_of_reach: it cannot darken what the spot lights)
    assert b["volumes_planned"] == 400 * len(types)
    assert (a["volumes_planned"] < b["volumes_planned"]) if "spot" in types else a["volumes_planned"] == 400
    _assert_same_where_lit(scene, inst, single)
    np.testing.assert_array_equal(inst.color, single.color)
    if camera is None:
        oracle = Oracle(scene)
        assert max(_mismatch(scene, inst, oracle)) < 1e-3


def test_camera_only_redraw_of_instances_plans_and_uploads_nothing(gpu_ready, monkeypatch):
    from shadow_addon.core.scene import camera_from_placement
    from shadow_addon.render.renderer import Renderer

    scene = _scene(("sun", "spot", "point"))
    r = Renderer()
    try:
        first = _render(scene, 8, monkeypatch, renderer=r).info[TECH]
        assert first["volumes_planned"] == 1200 and first["batches_built"] > 0
        for azim in (-55.0, -50.0):
            scene.camera = camera_from_placement(scene.center, scene.radius, elev=35, azim=azim, dist=5.0)
            frame = _render(scene, 8, monkeypatch, renderer=r)
            info = frame.info[TECH]
            assert (info["volumes_planned"], info["volumes_reused"], info["batches_built"]) == (0, 1200, 0)
            fresh = _render(scene, 8, monkeypatch)
            np.testing.assert_array_equal(frame.passes["visibility"], fresh.passes["visibility"])
            single = _render(scene, 8, monkeypatch, one_by_one=True)
            _assert_same_where_lit(scene, frame, single)
        scene.objects[3].matrix = scene.objects[3].matrix @ np.diag([1.0, 1.0, 1.2, 1.0])
        info = _render(scene, 8, monkeypatch, renderer=r).info[TECH]
        assert info["volumes_planned"] > 0  # a moved instance plans its object again
    finally:
        r.free()


def test_debug_counts_and_fog_of_instances(gpu_ready, monkeypatch):
    """``debug``: the counts and the volumes' fog of an instanced object are the per-object path's."""
    scene = _scene(("spot",), "low")
    single = _render(scene, 8, monkeypatch, one_by_one=True, debug=True)
    inst = _render(scene, 8, monkeypatch, debug=True)
    np.testing.assert_array_equal(inst.passes["sv_count"], single.passes["sv_count"])
    np.testing.assert_array_equal(inst.images["volumes"], single.images["volumes"])
    assert np.any(inst.passes["sv_count"] != 0)
