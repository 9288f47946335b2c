"""Shadow volumes' plain-numpy planning, without Blender: silhouettes, multiplicities, volume
triangles, the z-pass hull test, clip planes, the volume projection, the import rule.

Every check compares against something computed another way here (winding normals and
``np.unique`` edges, a slab test, the chain boundary of the drawn triangles), not against the
planning code itself.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from shadow_addon.core.mesh import TriMesh, load_obj
from shadow_addon.core.scene import Light
from shadow_addon.core.view import View, look_at, perspective
from shadow_addon.passes.shadow_volume import planning
from shadow_addon.passes.shadow_volume.adjacency import build_adjacency
from shadow_addon.passes.shadow_volume.planning import (
    Caster,
    MeshShape,
    SilhouettePlan,
    box_corners,
    light_params,
    near_rectangle,
    outside_hull,
    plan_silhouettes,
    receiver_box_planes,
    volume_projection,
    zpass_hull,
)
from tests.conftest import ROOT, asset
from tests.silhouettes import independent_multiplicities


def torus(n: int = 24, m: int = 12, r: float = 1.0, tube: float = 0.35) -> TriMesh:
    """A closed, consistently wound torus (not convex: silhouettes with inner loops)."""
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n, endpoint=False), np.linspace(0, 2 * np.pi, m, endpoint=False))
    u, v = u.T.reshape(-1), v.T.reshape(-1)
    pos = np.stack([(r + tube * np.cos(v)) * np.cos(u), (r + tube * np.cos(v)) * np.sin(u), tube * np.sin(v)], -1)
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    a, b = i * m + j, ((i + 1) % n) * m + j
    c, d = ((i + 1) % n) * m + (j + 1) % m, i * m + (j + 1) % m
    tris = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return TriMesh(pos, tris.astype(np.int32), name="torus")


class _Obj:
    def __init__(self, matrix):
        self.matrix = np.asarray(matrix, np.float64)


def planned_multiplicities(plan: SilhouettePlan, s: np.ndarray) -> dict:
    """unique edge -> m as the plan finds it (an edge's records summed)."""
    records, m = plan.silhouette(s)
    out: dict = {}
    for u, v, k in zip(plan.rec_u[records].tolist(), plan.rec_v[records].tolist(), m.tolist()):
        out[(u, v)] = out.get((u, v), 0) + k
    return {e: k for e, k in out.items() if k}


def lights_around(rng, count: int, radius: float):
    for k in range(count):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        if k % 2:
            yield Light("sun", np.zeros(3), -direction)
        else:
            yield Light("point", direction * radius * (2.0 + rng.random()), -direction)


def test_silhouette_edges_match_an_independent_count_on_a_closed_mesh():
    mesh = torus()
    plan = SilhouettePlan(mesh, build_adjacency(mesh))
    assert plan.closed and plan.n_records == 3 * len(mesh.triangles) // 2
    rng = np.random.default_rng(3)
    matrix = np.diag([1.2, 0.8, 1.0, 1.0])
    matrix[:3, 3] = (0.3, -0.2, 0.5)
    checked = 0
    for light in lights_around(rng, 12, 2.0):
        params = light_params(plan, matrix, light, "both")
        assert not params.front
        expected, s_ref, clearance = independent_multiplicities(mesh, params.light_obj, front=False)
        if clearance < 2.0:
            continue  # a face within the edge-on tolerance: rounding decides, not the rule
        s = plan.signs(params.light_obj, params.orientation, params.tolerance, False)
        assert np.array_equal(s[:-1], s_ref)
        got = planned_multiplicities(plan, s)
        assert got == {e: k for e, k in expected.items() if k}
        assert set(np.abs(list(got.values()))) == {2}  # lit next to unlit: d s + (-d)(-s)
        # front-only (what "auto" takes here): the same edges, each with |m| = 1
        front = light_params(plan, matrix, light, "auto")
        assert front.front
        s1 = plan.signs(front.light_obj, front.orientation, front.tolerance, True)
        got1 = planned_multiplicities(plan, s1)
        assert got1.keys() == got.keys() and set(np.abs(list(got1.values()))) == {1}
        checked += 1
    assert checked >= 8


def test_multiplicities_on_a_non_manifold_edge():
    """Three triangles on edge (0, 1): two records, and the sum of d * s over all three faces."""
    pos = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, 0, 1], [0.5, -1, 0]], float)
    tris = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]], np.int32)  # normals +z, +y, -z
    mesh = TriMesh(pos, tris)
    adj = build_adjacency(mesh)
    plan = SilhouettePlan(mesh, adj)
    assert adj.nonmanifold_edges == 1 and not plan.closed
    assert np.sum(np.all(adj.record_vertices == [0, 1], axis=1)) == 2
    light = Light("point", (0.5, 2.0, 3.0), (0.0, -1.0, -1.0))
    params = light_params(plan, np.eye(4), light, "auto")
    assert not params.front  # not closed: every face casts
    s = plan.signs(params.light_obj, params.orientation, params.tolerance, params.front)
    assert s.tolist() == [1, 1, -1, 0]  # faces the light, faces it, faces away; the empty slot
    got = planned_multiplicities(plan, s)
    # d: face 0 walks 0 -> 1 (+1), face 1 walks 1 -> 0 (-1), face 2 walks 0 -> 1 (+1)
    assert got[(0, 1)] == 1 * 1 + (-1) * 1 + 1 * (-1) == -1
    expected, _, _ = independent_multiplicities(mesh, params.light_obj, front=False)
    assert got == {e: k for e, k in expected.items() if k}


def chain_boundary(groups: dict) -> dict:
    """The boundary of the weighted triangles: undirected edge -> signed weight (a closed surface: all 0)."""
    out: dict = {}
    for weight, tris in groups.items():
        for a, b in ((0, 1), (1, 2), (2, 0)):
            u, v = tris[:, a].astype(np.int64), tris[:, b].astype(np.int64)
            sign = np.where(u < v, 1, -1)
            for key, w in zip(zip(np.minimum(u, v).tolist(), np.maximum(u, v).tolist()), (sign * weight).tolist()):
                out[key] = out.get(key, 0) + w
    return {k: w for k, w in out.items() if w}


@pytest.mark.parametrize("name", ["teapot.obj", "suzanne.obj", "torus"])
def test_volume_triangles_with_caps_are_closed_surfaces(name):
    """z-fail's quads and caps are a sum of closed triangle volumes, so their boundary vanishes on any
    mesh (open, non-manifold, closed); without caps (z-pass) it is the caps' boundary."""
    mesh = torus() if name == "torus" else load_obj(asset(name))[0]
    plan = SilhouettePlan(mesh, build_adjacency(mesh))
    rng = np.random.default_rng(11)
    radius = float(np.linalg.norm(mesh.positions.max(axis=0) - mesh.positions.min(axis=0)))
    for light in lights_around(rng, 4, radius):
        for mode in ("both", "front"):
            params = light_params(plan, np.eye(4), light, mode)
            s = plan.signs(params.light_obj, params.orientation, params.tolerance, params.front)
            records, m = plan.silhouette(s)
            closed = plan.volume_triangles(s, records, m, caps=True)
            assert chain_boundary(closed) == {}, (name, mode)
            open_ = plan.volume_triangles(s, records, m, caps=False)
            assert sum(len(t) for t in open_.values()) == 2 * len(records)
            if len(records):
                assert chain_boundary(open_) != {}


def _segment_hits_box(a, b, lo, hi) -> bool:
    """Slab test: does the segment a-b (b may be a direction to infinity: ``b = (dir, 0)``) meet the box?"""
    if b[3] == 0.0:
        d, t1 = b[:3], np.inf
    else:
        d, t1 = b[:3] - a, 1.0
    t0 = 0.0
    for k in range(3):
        if abs(d[k]) < 1e-15:
            if not lo[k] <= a[k] <= hi[k]:
                return False
            continue
        u, v = (lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]
        t0, t1 = max(t0, min(u, v)), min(t1, max(u, v))
        if t0 > t1:
            return False
    return True


def _camera() -> View:
    return View(320, 240, look_at((4.0, -5.0, 3.0), (0.0, 0.0, 0.5)), perspective(np.radians(50.0), 4 / 3, 0.1, 50.0))


def test_zpass_hull_is_conservative():
    """Whenever the test says an object's box misses the hull, no segment from a point of the near-plane
    rectangle to the light (a ray towards a sun) meets the box; boxes in the way are always caught."""
    rng = np.random.default_rng(7)
    view = _camera()
    quad = near_rectangle(view)
    uv = rng.random((400, 2))
    starts = quad[0] + uv[:, :1] * (quad[1] - quad[0]) + uv[:, 1:] * (quad[3] - quad[0])
    said_outside = caught = 0
    for trial in range(300):
        kind = ("point", "sun")[trial % 2]
        pos = view.position + rng.normal(size=3) * 3.0
        light = Light(kind, pos, rng.normal(size=3))
        end = np.append(-light.direction, 0.0) if kind == "sun" else np.append(light.position, 1.0)
        centre = view.position + rng.normal(size=3) * 2.0
        if trial % 5 == 0:  # right between the camera and the light
            target = end[:3] if kind == "point" else view.position + 2.0 * end[:3]
            centre = 0.5 * (view.position + target)
        lo, hi = centre - rng.random(3) * 0.5, centre + rng.random(3) * 0.5
        hull = zpass_hull(quad, light, 1e-4)
        outside = outside_hull(hull, box_corners(lo, hi, np.eye(4)))
        hits = any(_segment_hits_box(s, end, lo, hi) for s in starts)
        assert not (outside and hits), (trial, kind, lo, hi)
        said_outside += outside
        caught += hits and not outside
    assert said_outside > 100 and caught > 20  # the test does say "outside" often, and catches boxes in the way


def _lit_points(light, rng, n=300):
    """Points ``light`` lights (a spot: inside its cone; an area light: in front of its plane), within 8 m."""
    pts = light.position + rng.uniform(-8.0, 8.0, (20 * n, 3))
    d = pts - light.position
    if light.type == "spot":
        keep = d @ light.direction > np.linalg.norm(d, axis=1) * light.cos_outer
    else:
        keep = d @ light.direction > 0.0
    return pts[keep][:n]


def _emitter_points(light, rng, n=40):
    """Points of the light's shape a shadow ray may end at: a spot's sphere, an area light's rectangle."""
    if light.type == "spot":
        u = rng.normal(size=(n, 3))
        u *= (rng.random((n, 1)) ** (1 / 3)) * light.radius / np.linalg.norm(u, axis=1, keepdims=True)
        return light.position + u
    t = light.tangent
    b = np.cross(light.direction, t)
    uv = rng.uniform(-0.5, 0.5, (n, 2))
    return light.position + uv[:, :1] * light.size[0] * t + uv[:, 1:] * light.size[1] * b


@pytest.mark.parametrize("kind", ["spot", "area"])
def test_out_of_reach_leaves_out_only_boxes_no_shadow_ray_of_a_lit_point_meets(kind):
    """A box said out of the light's reach meets no segment from a point the light lights to a point of its
    shape (a spot with a radius: its sphere; an area light: its emitter); the test does leave boxes out, and
    keeps the ones in the way.  Suns and point lights reach everywhere."""
    rng = np.random.default_rng(11)
    said_out = kept_in_way = 0
    for trial in range(120):
        if kind == "spot":
            light = Light(
                "spot", rng.normal(size=3), rng.normal(size=3), spot_angle=rng.uniform(0.3, 2.8),
                radius=(0.0, 0.3, 1.0)[trial % 3],
            )  # fmt: skip
        else:
            direction = rng.normal(size=3)
            tangent = np.cross(direction, rng.normal(size=3))
            light = Light(
                "area", rng.normal(size=3), direction, size=(1.5, 0.7), tangent=tangent / np.linalg.norm(tangent)
            )
        centres = light.position + rng.uniform(-6.0, 6.0, (12, 3))
        halves = rng.uniform(0.05, 1.0, (12, 3))
        boxes = [(c - h, c + h) for c, h in zip(centres, halves)]
        out = planning.out_of_reach(light, np.stack([box_corners(lo, hi, np.eye(4)) for lo, hi in boxes]))
        lit, ends = _lit_points(light, rng), _emitter_points(light, rng)
        for (lo, hi), o in zip(boxes, out):
            hit = any(_segment_hits_box(p, np.append(e, 1.0), lo, hi) for p in lit[:60] for e in ends[:8])
            assert not (o and hit), (trial, lo, hi)
            said_out += bool(o)
            kept_in_way += hit
    assert said_out > 150 and kept_in_way > 100
    corners = box_corners(np.full(3, 5.0), np.full(3, 6.0), np.eye(4))[None]
    for other in (Light("sun", np.zeros(3), (0.0, 0.0, -1.0)), Light("point", np.zeros(3), (0.0, 0.0, -1.0))):
        assert not planning.out_of_reach(other, corners).any()


def test_near_rectangle_and_volume_projection():
    view = _camera()
    quad = near_rectangle(view)
    clip = np.c_[quad, np.ones(4)] @ view.view_proj.T
    assert np.allclose(clip[:, :2] / clip[:, 3:], [[-1, -1], [1, -1], [1, 1], [-1, 1]])
    vp = volume_projection(view.proj_matrix) @ view.view_matrix
    on_near = np.c_[quad, np.ones(4)] @ vp.T
    assert np.allclose(on_near[:, 2] / on_near[:, 3], -1.0)  # the near plane stays where it was
    forward = -view.view_matrix[2, :3]
    far = np.array([*forward, 0.0]) @ vp.T  # a point at infinity straight ahead
    assert -1.0 < far[2] / far[3] < 1.0
    ortho = View(8, 8, view.view_matrix, np.diag([0.5, 0.5, -0.1, 1.0]))
    assert near_rectangle(ortho) is None and np.all(volume_projection(ortho.proj_matrix)[2] == 0.0)


def test_receiver_box_planes_hold_every_box_and_the_near_rectangle():
    view = _camera()
    quad = near_rectangle(view)
    m = np.eye(4)
    m[:3, 3] = (0.5, 0.2, 0.0)
    boxes = [(np.zeros(3), np.ones(3), m), (-np.ones(3) * 2, np.zeros(3) - 1.5, np.eye(4))]
    planes = receiver_box_planes(boxes, quad, radius=1.0)
    assert planes.shape == (planning.CLIP_PLANES, 4)
    points = np.vstack([quad] + [box_corners(lo, hi, mat) for lo, hi, mat in boxes])
    side = np.c_[points, np.ones(len(points))] @ planes.T
    assert np.all(side >= 0.0) and np.all(side.min(axis=0) < 1e-3)  # tight, with the margin only
    bad = [(np.zeros(3), np.array([np.inf, 1.0, 1.0]), np.eye(4))]
    with np.errstate(invalid="ignore"):  # inf * 0 in the corners' transform
        assert receiver_box_planes(bad, quad, radius=1.0) is None


def test_light_params_follow_the_object():
    mesh = torus()
    shape = MeshShape(mesh, build_adjacency(mesh))
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0])
    light = Light("point", (0.0, 0.0, 3.0), (0.0, 0.0, -1.0))
    p = light_params(shape, mirror, light, "auto")
    assert p.orientation == -1.0 and p.front and np.allclose(p.light_obj, [0, 0, 3, 1])
    inside = Light("point", (1.0, 0.0, 0.0), (0.0, 0.0, -1.0))  # in the tube's bounds (the torus's box)
    assert not light_params(shape, np.eye(4), inside, "auto").front
    assert light_params(shape, np.eye(4), inside, "front").front
    sun = Light("sun", np.zeros(3), (0.0, 0.0, -1.0))
    q = light_params(shape, np.diag([2.0, 2.0, 2.0, 1.0]), sun, "both")
    assert np.allclose(q.light_obj, [0, 0, 1, 0]) and q.tolerance == planning.PLANE_TOLERANCE


def test_plan_silhouettes_takes_zpass_only_clear_of_the_hull():
    mesh = torus()
    plan = SilhouettePlan(mesh, build_adjacency(mesh))
    view = _camera()
    light = Light("point", (0.0, 0.0, 6.0), (0.0, 0.0, -1.0))
    clear, between = np.eye(4), np.eye(4)
    clear[:3, 3] = (-3.0, 4.0, 0.0)  # behind the light's side of the scene, off the camera's way
    between[:3, 3] = 0.5 * (view.position + light.position)  # right between the camera and the light
    casters = [Caster(0, _Obj(clear), plan), Caster(1, _Obj(between), plan)]
    far, near = plan_silhouettes(casters, light, near_rectangle(view), 1.0, "auto")
    assert far.zpass and far.caps == 0 and far.quads > 0
    assert not near.zpass and near.caps > 0
    (zfail,) = plan_silhouettes(casters[:1], light, None, 1.0, "auto")
    assert not zfail.zpass and zfail.quads == far.quads and zfail.caps > 0


def test_volume_cache_keeps_light_space_volumes_for_a_moved_camera():
    """With a cache, a second plan for the same casters and light under another camera takes every
    caster's volumes from it (the z-pass choice made again) and gives the triangles an uncached plan gives."""
    mesh = torus()
    plan = SilhouettePlan(mesh, build_adjacency(mesh))
    light = Light("point", (0.0, 0.0, 6.0), (0.0, 0.0, -1.0))
    clear, between = np.eye(4), np.eye(4)
    clear[:3, 3] = (-3.0, 4.0, 0.0)
    view = _camera()
    between[:3, 3] = 0.5 * (view.position + light.position)

    class Obj(_Obj):
        def __init__(self, matrix):
            super().__init__(matrix)
            self.mesh = mesh

    casters = [Caster(0, Obj(clear), plan), Caster(1, Obj(between), plan)]
    cache = planning.VolumeCache(1 << 30)
    first = plan_silhouettes(casters, light, near_rectangle(view), 1.0, "auto", cache=cache)
    assert cache.counters == {"volumes_planned": 2, "volumes_reused": 0, "volumes_uncached": 0}
    cache.end_frame()
    # the camera alone changes (no near plane: z-fail everywhere): nothing is planned again
    second = plan_silhouettes(casters, light, None, 1.0, "auto", cache=cache)
    assert cache.counters["volumes_planned"] == 2 and cache.counters["volumes_reused"] == 2
    assert [v.light_space for v in second] == [v.light_space for v in first]
    fresh = plan_silhouettes(casters, light, None, 1.0, "auto")
    for got, want in zip(second, fresh):
        assert got.zpass == want.zpass and (got.quads, got.caps) == (want.quads, want.caps)
        assert got.groups.keys() == want.groups.keys()
        assert all(np.array_equal(got.groups[k], want.groups[k]) for k in want.groups)
    cache.end_frame()
    # a moved light plans anew; what the frame did not use is dropped at its end
    moved = Light("point", (0.5, 0.0, 6.0), (0.0, 0.0, -1.0))
    plan_silhouettes(casters[:1], moved, None, 1.0, "auto", cache=cache)
    assert cache.counters["volumes_planned"] == 3
    cache.end_frame()
    assert len(cache) == 1
    # past the budget a plan is used for its frame and not kept
    small = planning.VolumeCache(1)
    plan_silhouettes(casters, light, None, 1.0, "auto", cache=small)
    small.end_frame()
    assert small.counters["volumes_uncached"] == 2 and len(small) == 0


def test_planning_imports_without_blender():
    """The plain-numpy modules import with bpy, gpu, mathutils and bmesh unavailable, and the
    package's GPU names are loaded only when asked for."""
    code = (
        "import sys\n"
        "for m in ('bpy', 'gpu', 'mathutils', 'bmesh'): sys.modules[m] = None\n"
        "import shadow_addon.passes.shadow_volume as sv\n"
        "from shadow_addon.passes.shadow_volume import adjacency, frame, interface, planning\n"
        "assert sv.zpass_hull is planning.zpass_hull\n"
        "try:\n"
        "    sv.ShadowVolume\n"
        "except ImportError:\n"
        "    print('ok')\n"
    )
    env = dict(os.environ, PYTHONPATH=ROOT)
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, env=env)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
