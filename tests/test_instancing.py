"""GPU instancing on the real GPU: an instanced scene renders as its objects drawn one by one, every
shadow technique's visibility is as close to the exact oracle, and instances outside a frustum are culled."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import asset

W, H = 240, 135


def _instanced_scene(n_side=20, far=0):
    """``n_side``^2 Suzannes (random turns, non-uniform scales, every fifth mirrored) on the checker floor,
    a sun and a spot; ``far`` more copies 1 km away (outside every frustum)."""
    from shadow_addon.core.mesh import load_obj
    from shadow_addon.core.scene import SceneObject, camera_from_placement, light_from_placement, scene_from_mesh

    mesh, axes = load_obj(asset("suzanne.obj"))
    scene = scene_from_mesh(mesh, axes)
    m0, floor = scene.objects[0].matrix, scene.objects[1]
    rng = np.random.default_rng(7)
    objs = []
    xs = np.linspace(-4.2, 4.2, n_side)
    for i, x in enumerate(xs):
        for j, y in enumerate(xs):
            a = rng.uniform(0, 2 * np.pi)
            turn = np.eye(4)
            turn[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
            scale = np.diag([0.16 * rng.uniform(0.7, 1.4), 0.16, 0.16 * rng.uniform(0.7, 1.4), 1.0])
            if (i + j) % 5 == 0:
                scale[1, 1] *= -1.0  # mirrored
            move = np.eye(4)
            move[:3, 3] = (x, y, 0.0)
            objs.append(SceneObject(mesh, move @ turn @ scale @ m0, color=(0.7, 0.6, 0.5), name=f"m{i}_{j}"))
    for k in range(far):
        move = np.eye(4)
        move[:3, 3] = (1000.0 + k, 0.0, 0.0)
        objs.append(SceneObject(mesh, move @ m0, color=(0.7, 0.6, 0.5), name=f"far{k}"))
    scene.objects = objs + [floor]
    scene.lights = [
        light_from_placement(t, scene.center, scene.radius, elev=50, azim=30 + 100 * k)
        for k, t in enumerate(("sun", "spot"))
    ]
    scene.camera = camera_from_placement(scene.center, scene.radius, elev=35, azim=-60, dist=5.0)
    return scene


@pytest.fixture(scope="module")
def scene():
    return _instanced_scene()


def _render(renderer, scene, technique, min_count, monkeypatch):
    from shadow_addon.render import instancing, merge

    monkeypatch.setattr(instancing, "MIN_INSTANCES", min_count)
    monkeypatch.setattr(merge, "ENABLED", False)  # one by one means one by one (merging has its own test_merge.py)
    renderer.resources.stats.clear()
    frame = renderer.render(scene, scene.camera.view(W, H), technique, passes=True)
    return frame, {k: v for k, v in renderer.resources.stats.items() if "instances" in k}


def _mismatch(scene, frame, oracle):
    from shadow_addon.core.scene import light_mask
    from shadow_addon.reference.metrics import shadow_metrics

    pos, nor = frame.passes["position"], frame.passes["normal"]
    out = []
    for i, light in enumerate(scene.lights):
        mask = light_mask(light, pos, nor)
        exact = oracle.shadow_visibility(pos, nor, light, mask=mask)
        out.append(shadow_metrics(frame.passes["visibility"][i], exact, mask)["mismatch"])
    return out


@pytest.mark.parametrize("technique", ["shadow-map", "shadow-volume", "ssao+shadow-map"])
def test_instanced_scene_renders_as_its_objects_one_by_one(renderer, scene, technique, monkeypatch):
    from shadow_addon.reference.oracle import Oracle

    single, none_drawn = _render(renderer, scene, technique, 0, monkeypatch)
    inst, drawn = _render(renderer, scene, technique, 8, monkeypatch)
    assert not none_drawn  # grouping off: no instanced draw at all
    assert drawn["gbuffer_instances_drawn"] + drawn["gbuffer_instances_culled"] == 400
    if "shadow-map" in technique:
        assert drawn["depth_instances_drawn"] > 0
    diff = np.abs(inst.color[..., :3] - single.color[..., :3])
    assert float(diff.max()) < 0.02, float(diff.max())
    assert float(np.mean(diff.max(axis=-1) > 2e-3)) < 0.001
    np.testing.assert_array_equal(inst.color[..., 3], single.color[..., 3])
    oracle = Oracle(scene)
    ours, theirs = _mismatch(scene, inst, oracle), _mismatch(scene, single, oracle)
    for a, b in zip(ours, theirs):
        assert a <= b + 2e-4, (ours, theirs)
    if technique == "shadow-volume":
        assert max(ours) < 1e-3


def test_instances_outside_the_view_are_not_drawn(renderer, monkeypatch):
    """50 copies 1 km away are culled by every pass, and the picture is the one without them."""
    far = _instanced_scene(n_side=6, far=50)
    near = _instanced_scene(n_side=6)
    near.camera = far.camera
    frame, drawn = _render(renderer, far, "none", 8, monkeypatch)
    assert drawn["gbuffer_instances_drawn"] + drawn["gbuffer_instances_culled"] == 86
    assert drawn["gbuffer_instances_culled"] >= 50
    alone, _ = _render(renderer, near, "none", 8, monkeypatch)
    np.testing.assert_array_equal(frame.color, alone.color)
    # the shadow maps' slots: the spot's frustum holds none of the far copies (the sun's fits all casters)
    _, drawn = _render(renderer, far, "shadow-map", 8, monkeypatch)
    assert drawn["depth_instances_culled"] >= 50


def test_an_instanced_blended_object_is_drawn_once_per_instance(renderer, monkeypatch):
    """Code that works per placement (the transparency pass, shadow volumes) sees every instance."""
    import dataclasses

    from shadow_addon.core.scene import Material

    base = _instanced_scene(n_side=3)
    glass = Material("glass", color=(0.2, 0.4, 0.9), alpha=0.5, blend="blend")
    objs = [dataclasses.replace(o, materials=[glass]) if not o.is_floor else o for o in base.objects]
    one_by_one = dataclasses.replace(base, objects=objs)
    mats = np.stack([o.matrix for o in objs if not o.is_floor])
    grouped = dataclasses.replace(
        base, objects=[dataclasses.replace(objs[0], instances=mats), *[o for o in objs if o.is_floor]]
    )
    a, _ = _render(renderer, one_by_one, "shadow-volume", 0, monkeypatch)
    b, _ = _render(renderer, grouped, "shadow-volume", 0, monkeypatch)
    assert float(np.abs(a.color - b.color).max()) < 1e-3


def test_direction_bins_leave_the_g_buffer_as_it_was(renderer, monkeypatch):
    """Closed spheres instanced far from the camera are drawn by direction bins (``gbuffer._instance_bins``): fewer
    triangles reach the GPU, and the G-buffer (positions, normals) and the picture are the same bit for bit as with
    every triangle drawn; mirrored and turned instances, and ones near the camera (bin -1), included."""
    from shadow_addon.core.mesh import floor_mesh
    from shadow_addon.core.scene import CameraSpec, Light, Scene, SceneObject
    from shadow_addon.core.synthetic import sphere_for
    from shadow_addon.core.view import look_at
    from shadow_addon.passes import gbuffer

    mesh = sphere_for(2000)
    rng = np.random.default_rng(5)
    objs = [SceneObject(floor_mesh(40.0), np.eye(4), checker=0.5)]
    for i in range(300):
        m = np.eye(4)
        m[:3, :3] = np.diag(rng.uniform(0.1, 0.3, 3)) @ np.linalg.qr(rng.normal(size=(3, 3)))[0]
        m[:3, 3] = (rng.uniform(-12, 12), rng.uniform(-12, 12), 0.3)
        if i < 3:  # three right before the camera: nearer than BIN_FAR radii
            m[:3, 3] = (0.3 * i, -14.0, 4.6)
        objs.append(SceneObject(mesh, m, name=f"s{i}"))
    scene = Scene(
        objs, [Light("sun", np.zeros(3), (0.3, 0.2, -1.0))], CameraSpec(look_at(np.array([0.0, -16, 5]), np.zeros(3)))
    )
    view = scene.camera.view(W, H)
    stats = renderer.resources.stats
    before = stats["gbuffer_bins_drawn"]
    binned = renderer.render(scene, view, "none", passes=True)
    drawn = stats["gbuffer_bins_drawn"]
    assert drawn - before >= 10
    monkeypatch.setattr(gbuffer, "BIN_TRIANGLES", 10**9)
    plain = renderer.render(scene, view, "none", passes=True)
    assert stats["gbuffer_bins_drawn"] == drawn  # every triangle this time
    for k in ("position", "normal"):
        np.testing.assert_array_equal(binned.passes[k], plain.passes[k])
    np.testing.assert_array_equal(binned.color, plain.color)
    assert np.isfinite(binned.passes["position"]).any()
