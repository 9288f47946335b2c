"""Shadow volumes of instanced objects planned for all instances at once (``passes/shadow_volume/instanced.py``),
without Blender: every instance's signs, silhouette quads and caps equal the per-object plan of that instance
(``planning.SilhouettePlan`` with the instance's own matrix), and the view culling keeps every instance whose
volume reaches the view."""

from __future__ import annotations

import numpy as np
import pytest

from shadow_addon.core.mesh import load_obj
from shadow_addon.core.scene import Light, SceneObject
from shadow_addon.core.view import look_at, perspective
from shadow_addon.passes.shadow_volume import instanced, planning
from shadow_addon.passes.shadow_volume.adjacency import build_adjacency
from shadow_addon.passes.shadow_volume.planning import Caster, SilhouettePlan, light_params, volume_projection
from tests.conftest import asset


def _matrices(n: int, seed: int = 3) -> np.ndarray:
    """Random turns, non-uniform scales and moves; every third mirrored."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        m = np.eye(4)
        m[:3, :3] = q @ np.diag(rng.uniform(0.5, 1.5, 3) * (-1 if k % 3 == 0 else 1))
        m[:3, 3] = rng.uniform(-4, 4, 3)
        out.append(m)
    return np.array(out)


def _lights():
    return [
        Light("sun", np.zeros(3), np.array([0.3, -0.2, -1.0])),
        Light("point", np.array([1.0, 2.0, 6.0]), np.array([0.0, 0.0, -1.0])),
        Light("point", np.array([0.2, -0.1, 0.1]), np.array([0.0, 0.0, -1.0])),  # inside some instances
    ]


def _decode(codes: np.ndarray, v: int):
    """Triangles of codes as (instance, weight, vertex-buffer indices) rows."""
    inst = codes[:, 0] // (4 * v)
    rest = codes - (inst * 4 * v)[:, None]
    return inst, (rest[:, 0] & 1) + 1, rest >> 1


@pytest.mark.parametrize("name", ["suzanne.obj", "dodecahedron.obj"])
@pytest.mark.parametrize("casters", ["auto", "both", "front"])
def test_every_instance_plans_as_its_own_object(name, casters):
    mesh, _ = load_obj(asset(name))
    plan = SilhouettePlan(mesh, build_adjacency(mesh))
    mats = _matrices(12)
    for light in _lights():
        ls = instanced.InstancedLightSpace(plan, mats, light, casters)
        everyone = np.arange(len(mats))
        quads = ls.quads(everyone)
        caps = ls.caps(everyone)
        qi, qw, qt = _decode(quads, plan.n_vertices)
        ci, cw, ct = _decode(caps, plan.n_vertices)
        assert np.all(cw == 1)
        for n, m in enumerate(mats):
            p = light_params(plan, m, light, casters)
            assert bool(ls.lights.front[n]) == p.front and ls.lights.orientation[n] == p.orientation
            s = plan.signs(p.light_obj, p.orientation, p.tolerance, p.front)
            np.testing.assert_array_equal(ls.signs[n], s)
            records, mult = plan.silhouette(s)
            groups = plan.volume_triangles(s, records, mult, caps=False)
            got = {w: qt[(qi == n) & (qw == w)] for w in (1, 2)}
            for w in (1, 2):
                want = groups.get(w, np.zeros((0, 3), np.int32))
                np.testing.assert_array_equal(np.sort(got[w], axis=0), np.sort(want, axis=0))
            with_caps = plan.volume_triangles(s, records, mult, caps=True).get(1, np.zeros((0, 3), np.int32))
            mine = np.concatenate([got[1], ct[ci == n]])
            assert sorted(map(tuple, mine)) == sorted(map(tuple, with_caps))


def test_a_subset_of_instances_takes_only_their_quads():
    mesh, _ = load_obj(asset("suzanne.obj"))
    plan = SilhouettePlan(mesh, build_adjacency(mesh))
    mats = _matrices(9)
    ls = instanced.InstancedLightSpace(plan, mats, _lights()[0], "auto")
    sub = np.array([1, 4, 5, 8])
    inst, _, _ = _decode(ls.quads(sub), plan.n_vertices)
    assert set(inst.tolist()) <= set(sub.tolist())
    full, _, _ = _decode(ls.quads(np.arange(9)), plan.n_vertices)
    for n in sub:
        assert np.count_nonzero(inst == n) == np.count_nonzero(full == n) > 0


def test_closed_form_inverse_and_determinant():
    mats = _matrices(20)
    np.testing.assert_allclose(instanced.inverse_rows(mats), np.linalg.inv(mats), rtol=0, atol=1e-12)
    np.testing.assert_allclose(instanced.det3(mats[:, :3, :3]), np.linalg.det(mats[:, :3, :3]), rtol=1e-12)
    mats[4, 3] = (0.1, 0.0, 0.0, 1.0)  # not affine: LAPACK's inverse
    np.testing.assert_allclose(instanced.inverse_rows(mats), np.linalg.inv(mats), rtol=0, atol=1e-12)


def test_invertible_rows_and_code_limit():
    mats = _matrices(4)
    mats[1, :3, :3] = 0.0
    mats[2, 0, 0] = np.nan
    np.testing.assert_array_equal(instanced.invertible_rows(mats), [planning.invertible(m) for m in mats])
    assert instanced.fits(1000, 10_000) and not instanced.fits(2_000_000, 300)


def test_culling_keeps_every_instance_whose_volume_is_drawn():
    """An instance is culled only if no point of its volume (box points and their rays away from the light,
    sampled) lies in the view's clip volume."""
    mesh, _ = load_obj(asset("dodecahedron.obj"))
    plan = SilhouettePlan(mesh, build_adjacency(mesh))
    rng = np.random.default_rng(5)
    mats = np.repeat(np.eye(4)[None], 300, axis=0) * 0.4
    mats[:, 3, 3] = 1.0
    mats[:, :3, 3] = rng.uniform(-30, 30, (300, 3))
    view = look_at(np.array([0.0, -12.0, 4.0]), np.zeros(3), np.array([0.0, 0.0, 1.0]))
    vp = volume_projection(perspective(np.radians(50.0), 16 / 9, 0.1, 100.0)) @ view
    corners = instanced.instance_corners(plan, mats)
    for light in _lights()[:2]:
        seen = instanced.reaches_view(corners, vp, light, 20.0)
        assert 0 < seen.sum() < len(mats)
        t = rng.uniform(0, 1, (300, 64, 3))
        pts = corners.min(axis=1)[:, None] + t * (corners.max(axis=1) - corners.min(axis=1))[:, None]
        away = np.broadcast_to(light.direction, pts.shape) if light.type == "sun" else pts - light.position
        for far in (0.0, 1.0, 10.0, 1e3):
            clip = (pts + far * away) @ vp[:, :3].T + vp[:, 3]
            x, y, z, w = np.moveaxis(clip, -1, 0)
            inside = (np.abs(x) <= w) & (np.abs(y) <= w) & (z >= -w)
            assert not np.any(inside.any(axis=1) & ~seen)


def test_plan_counts_quads_caps_and_reuse():
    mesh, _ = load_obj(asset("suzanne.obj"))
    plan = SilhouettePlan(mesh, build_adjacency(mesh))
    mats = _matrices(6)
    obj = SceneObject(mesh, mats[0], instances=mats)
    caster = instanced.InstancedCaster(0, obj, plan, mats)
    cache = planning.VolumeCache(1 << 30)
    view = look_at(np.array([0.0, -30.0, 10.0]), np.zeros(3), np.array([0.0, 0.0, 1.0]))
    vp = volume_projection(perspective(np.radians(50.0), 16 / 9, 0.1, 100.0)) @ view
    light = _lights()[1]
    (v,) = instanced.plan_instanced_casters([caster], light, None, vp, 20.0, "auto", cache)
    assert cache.counters["volumes_planned"] == 6 and len(v.zpass) == 0  # no near quad: z-fail everywhere
    assert v.caps == len(v.light_space.caps(v.zfail)) and v.quads == len(v.light_space.quads(v.zfail)) // 2
    cache.end_frame()
    (w,) = instanced.plan_instanced_casters([caster], light, None, vp, 20.0, "auto", cache)
    assert w.light_space is v.light_space and cache.counters["volumes_reused"] == 6
    single = [Caster(k, obj.instance(k), plan) for k in range(6)]
    per = planning.plan_silhouettes(single, light, None, 20.0, "auto")
    drawn = set(v.zfail.tolist()) | set(v.zpass.tolist())
    assert v.quads == sum(per[k].quads for k in drawn) and v.culled == 6 - len(drawn)
    assert v.caps == sum(per[k].caps for k in drawn)


def test_quad_runs_draw_the_selected_instances_and_never_the_others():
    rng = np.random.default_rng(11)
    for _ in range(50):
        n = 60
        counts = rng.integers(0, 4, n)
        starts = np.concatenate([[0], np.cumsum(counts)])
        mode = rng.integers(0, 3, n)  # 0 z-pass, 1 z-fail, 2 culled
        sel, other = np.flatnonzero(mode == 0), np.flatnonzero(mode == 1)
        runs = instanced.quad_runs(sel, other, starts, max_gap=3)
        drawn = np.zeros(starts[-1], int)
        for a, b in runs:
            drawn[a:b] += 1
        owner = np.repeat(np.arange(n), counts)
        assert np.all(drawn <= 1)
        assert np.all(drawn[np.isin(owner, sel)] == 1) and np.all(drawn[np.isin(owner, other)] == 0)
