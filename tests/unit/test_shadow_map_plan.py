"""Shadow-map planning in plain numpy (no bpy, no GPU): slots, support points, sizes, footprints, chunks.

These run without Blender: the planning modules of ``shadow_addon.passes.shadow_map`` import no
``bpy``, ``gpu``, ``mathutils`` or ``bmesh`` (the first test proves it in a clean process).
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from shadow_addon.core.mesh import TriMesh, load_obj  # noqa: E402
from shadow_addon.core.scene import (  # noqa: E402
    SceneObject,
    light_from_placement,
    normalising_matrix,
    scene_from_mesh,
)
from shadow_addon.passes.shadow_map import chunks, slots  # noqa: E402
from shadow_addon.passes.shadow_map.settings import MIN_SIZE, SETTINGS, margin_texels  # noqa: E402

PLANNING = ("settings", "slots", "caps", "chunks", "enclosure")


def test_planning_imports_without_blender():
    """bpy, gpu, mathutils and bmesh made unimportable: the planning modules and the package still import."""
    code = (
        "import sys\n"
        "for m in ('bpy', 'gpu', 'mathutils', 'bmesh'): sys.modules[m] = None\n"
        + "".join(f"import shadow_addon.passes.shadow_map.{m}\n" for m in PLANNING)
        + "import shadow_addon.passes.shadow_map as sm\n"
        "assert sm.hole_caps and sm.light_slots and sm.chunk_ranges\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
    # the GPU side does need Blender: the same trick makes it fail (the test above can fail)
    bad = code.replace("print('ok')", "import shadow_addon.passes.shadow_map.technique")
    assert subprocess.run([sys.executable, "-c", bad], cwd=ROOT, capture_output=True).returncode != 0


def _asset(name):
    return os.path.join(ROOT, "assets", name)


def _scene(name="fandisk", lights=(("sun", 30.0, 30.0, 4.0),)):
    mesh, axes = load_obj(_asset(f"{name}.obj"))
    _, center, radius = normalising_matrix(mesh, axes)
    ls = [light_from_placement(t, center, radius, elev=e, azim=a, dist=d) for t, e, a, d in lights]
    return scene_from_mesh(mesh, axes, lights=ls)


def _every_vertex(pts):
    return np.arange(len(pts))


def _settings(**kw):
    out = {s.key: s.default for s in SETTINGS}
    out.update(kw)
    return out


def _project(slot, pts, size):
    clip = np.c_[pts, np.ones(len(pts))] @ slot.lookup_matrix(size).T
    return (clip[:, :2] / clip[:, 3:4] * 0.5 + 0.5) * size


def test_slots_hold_every_caster_inside_the_padded_window():
    """Sun, spot and point light: every caster vertex projects inside its slot's window, at least the
    filter's margin from the edge; the point light gets only faces that see casters."""
    scene = _scene(lights=(("sun", 30.0, 30.0, 4.0), ("spot", 45.0, 120.0, 4.0), ("point", 40.0, 250.0, 4.0)))
    settings = _settings(resolution="fixed")
    world = slots.world_support(scene, lambda mesh: slots.support_points(mesh, _every_vertex))
    layouts, per_light, casters = slots.plan_slots(scene, settings, world)
    assert layouts == ["single", "single", "cube"]
    assert [o.is_floor for o in casters[0]] == [False]  # the floor casts only from below
    margin = margin_texels(settings["filter"])
    pts = np.concatenate([o.world_positions() for o in casters[0]])
    layers = [s.layer for ls in per_light for s in ls if s is not None]
    assert layers == list(range(len(layers)))
    light = scene.lights[2]
    for li, ls in enumerate(per_light):
        for s in ls:
            if s is None:
                continue
            if li == 2:  # a cube face holds the casters whose major axis from the light is its own
                d = pts - light.position
                axis, sign = divmod(s.face, 2)
                major = np.argmax(np.abs(d), axis=1) == axis
                mine = pts[major & ((d[:, axis] >= 0) == (sign == 0))]
            else:
                mine = pts
            t = _project(s, mine, 2048)
            assert np.all(t >= margin - 1e-3) and np.all(t <= 2048 - margin + 1e-3), (li, t.min(), t.max())
    faces = [s for s in per_light[2] if s is not None]
    assert 1 <= len(faces) <= 3


def test_layer_lookup_lands_on_the_texels_the_depth_pass_drew():
    """World -> layer lookup agrees with a smaller slot's viewport, centred exactly or not (odd margins)."""
    from shadow_addon.core.view import look_at, perspective

    size = 2048
    for resolution in (1024, 1023, 2047):
        slot = slots.Slot(look_at((0, 0, 5), (0, 0, 0)), perspective(np.radians(50), 1.0, 0.5, 20), 0.5, 20, True, 0, 0)
        slot.resolution = resolution
        pts = np.array([[0.3, -0.7, 0.2, 1.0], [-1.1, 0.4, -0.5, 1.0], [0.0, 0.0, 0.0, 1.0]])
        clip = pts @ slot.view_proj.T
        x0, _, res, _ = slot.viewport(size)
        want = x0 + (clip[:, :2] / clip[:, 3:4] + 1.0) / 2.0 * res
        got = _project(slot, pts[:, :3], size)
        np.testing.assert_allclose(got, want, atol=1e-6)


def test_frustum_maps_the_window_corners_to_clip_corners():
    m = slots.frustum(-0.2, 0.6, -0.3, 0.1, 0.5, 10.0)
    for x, y, z in ((-0.2, -0.3, -0.5), (0.6, 0.1, -0.5)):
        c = m @ np.array([x, y, z, 1.0])
        np.testing.assert_allclose(c[:3] / c[3], [np.sign(x - 0.2), np.sign(y + 0.1), -1.0], atol=1e-12)
    far = m @ np.array([0.0, 0.0, -10.0, 1.0])
    assert far[2] / far[3] == pytest.approx(1.0)


def test_support_points_keep_the_box_and_fall_back_to_every_vertex():
    scene = _scene()
    mesh = scene.objects[0].mesh
    used = np.unique(mesh.triangles)

    def corner_only(pts):  # a "hull" that lost points: the box check keeps every vertex
        return np.array([int(np.argmin(pts[:, 0])), int(np.argmax(pts[:, 0])), 0, 1])

    def fails(pts):
        raise RuntimeError("no hull")

    for hull in (corner_only, fails):
        pts, centroid, count = slots.support_points(mesh, hull)
        assert len(pts) == len(used) and count == len(used)
    pts, centroid, count = slots.support_points(mesh, _every_vertex)
    np.testing.assert_allclose(centroid, mesh.positions[used].mean(axis=0))


def test_screen_map_size_rule():
    scene = _scene()
    casters = [o for o in scene.objects if not o.is_floor]
    views = {w: scene.camera.view(w, w * 3 // 4) for w in (160, 1280, 4000)}
    sizes = {w: slots.screen_map_size(scene, view, casters, 2048) for w, view in views.items()}
    assert sizes[160] == MIN_SIZE
    assert sizes[4000] == 2048
    assert 512 < sizes[1280] < 2048 and sizes[1280] % slots.SCREEN_SIZE_STEP == 0
    assert slots.screen_map_size(scene, scene.camera.view(64, 48), [], 1536) == 1536  # no caster: the limit


def test_footprint_holds_the_casters_and_is_smaller_than_the_view():
    scene = _scene(lights=(("spot", 45.0, 30.0, 4.0),))
    settings = _settings()
    view = scene.camera.view(320, 240)
    world = slots.world_support(scene, lambda mesh: slots.support_points(mesh, _every_vertex))
    _, per_light, casters = slots.plan_slots(scene, settings, world)
    rect = slots.shadow_footprint(scene.lights[0], casters[0], per_light[0], scene, view, 20.0, world)
    assert rect is not None and 0 < rect[2] * rect[3] < 320 * 240
    pts = np.concatenate([o.world_positions() for o in casters[0]])
    clip = np.c_[pts, np.ones(len(pts))] @ (view.proj_matrix @ view.view_matrix).T
    px = (clip[:, :2] / clip[:, 3:4] * 0.5 + 0.5) * [320, 240]
    inside = np.all((px >= rect[:2]) & (px <= np.add(rect[:2], rect[2:])), axis=1)
    onscreen = np.all((px >= 0) & (px <= [320, 240]), axis=1)
    assert np.all(inside[onscreen])  # the casters are in their own shadow's footprint
    assert slots.shadow_footprint(scene.lights[0], [], per_light[0], scene, view, 20.0, world) == (0, 0, 0, 0)


def test_union_rect():
    assert slots.union_rect([(0, 0, 10, 10), (5, 5, 10, 10)], 100, 100) == (0, 0, 15, 15)
    assert slots.union_rect([(0, 0, 10, 10), None], 100, 100) is None
    assert slots.union_rect([(0, 0, 0, 0)], 100, 100) == (0, 0, 0, 0)
    assert slots.union_rect([(0, 0, 100, 100)], 100, 100) is None


def test_morton_chunks_keep_every_triangle_inside_its_chunk_box():
    mesh = load_obj(_asset("stanford-bunny.obj"))[0]
    tris, bounds = chunks.morton_chunks(mesh)
    assert sorted(map(tuple, tris)) == sorted(map(tuple, np.asarray(mesh.triangles)))
    assert len(bounds) == -(-len(tris) // chunks.CHUNK_TRIANGLES)
    corners = mesh.positions[tris]
    chunk = np.arange(len(tris)) // chunks.CHUNK_TRIANGLES
    assert np.all(corners.min(axis=1) >= bounds[chunk, 0]) and np.all(corners.max(axis=1) <= bounds[chunk, 1])
    # a clip volume around one corner of the mesh keeps few chunks; the identity around all keeps all
    lo, hi = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
    every = chunks.chunk_ranges(bounds, _box_mvp(lo, hi))
    assert every == [[0, len(bounds) * chunks.CHUNK_TRIANGLES]]
    few = chunks.chunk_ranges(bounds, _box_mvp(lo, lo + 0.2 * (hi - lo)))
    assert 0 < sum(c for _, c in few) < 0.5 * len(tris)


def _box_mvp(lo, hi):
    """An orthographic 'clip' matrix mapping the box lo..hi onto [-1, 1]^3."""
    m = np.eye(4)
    m[:3, :3] = np.diag(2.0 / (hi - lo))
    m[:3, 3] = -(hi + lo) / (hi - lo)
    return m


def open_box(n=8):
    """A unit cube without its top face (a box open upwards), wound outwards."""
    from shadow_addon.core.mesh import weld

    points, tris = [], []
    for o, u, v in (
        ((0, 0, 0), (0, 1, 0), (1, 0, 0)),
        ((0, 0, 0), (1, 0, 0), (0, 0, 1)),
        ((1, 1, 0), (-1, 0, 0), (0, 0, 1)),
        ((0, 1, 0), (0, -1, 0), (0, 0, 1)),
        ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    ):
        base = len(points)
        points += [
            np.add(o, np.add(np.multiply(u, i / n), np.multiply(v, j / n))) for j in range(n + 1) for i in range(n + 1)
        ]
        for j in range(n):
            for i in range(n):
                a = base + j * (n + 1) + i
                tris += [(a, a + 1, a + n + 2), (a, a + n + 2, a + n + 1)]
    pos, tri = weld(np.array(points, float), np.array(tris, np.int32))
    return TriMesh(pos, tri, name="open box")


def test_hole_caps_close_the_open_box_facing_out():
    from shadow_addon.passes.shadow_map.caps import hole_caps

    box = open_box()
    caps = hole_caps(box)
    normal = np.cross(caps[:, 1] - caps[:, 0], caps[:, 2] - caps[:, 0])
    assert np.all(normal[:, 2] > 0) and np.sum(normal[:, 2]) / 2 == pytest.approx(1.0)
    assert np.allclose(caps[..., 2], 1.0)
    flipped = TriMesh(box.positions, box.triangles[:, ::-1].copy(), name="inside out")
    assert hole_caps(flipped) is None  # faces pointing inwards
    closed = load_obj(_asset("fandisk.obj"))[0]
    assert len(hole_caps(closed)) == 0


def test_a_merged_buckets_caps_are_its_members_caps_placed():
    """caps.merged_caps (a rebuilt bucket's caps from its members' own) against hole_caps of the baked bucket: the
    same caps, wound the same way, a mirrored member included; one member that can never be culled: None."""
    from shadow_addon.passes.shadow_map.caps import hole_caps, merged_caps
    from shadow_addon.render.merge import _build_bucket

    box = open_box()
    matrices = []
    for k, (scale, turn) in enumerate([((1, 1, 1), 0.0), ((2.0, 0.5, 1.5), 0.7), ((-1.0, 1.0, 1.0), 2.1)]):
        c, s = np.cos(turn), np.sin(turn)
        m = np.eye(4)
        m[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag(scale)
        m[:3, 3] = (3.0 * k, 1.0, 0.5)
        matrices.append(m)
    members = [SceneObject(box, m, name=f"box{k}") for k, m in enumerate(matrices)]
    bucket = _build_bucket(members, "bucket").mesh
    placed, whole = merged_caps(bucket.__dict__["members"], hole_caps), hole_caps(bucket)
    assert placed.shape == whole.shape == (3 * len(hole_caps(box)), 3, 3)

    def key(caps):  # each cap by its centroid and its (winding-given) normal, in a fixed order
        rows = np.column_stack([caps.mean(axis=1), np.cross(caps[:, 1] - caps[:, 0], caps[:, 2] - caps[:, 0])])
        return rows[np.lexsort(np.round(rows, 9).T[::-1])]

    assert np.allclose(key(placed), key(whole), atol=1e-9)
    flipped = TriMesh(box.positions, box.triangles[:, ::-1].copy(), name="inside out")
    members.append(SceneObject(flipped, np.eye(4), name="inwards"))
    assert merged_caps(_build_bucket(members, "b2").mesh.__dict__["members"], hole_caps) is None


def test_the_slot_memo_keeps_each_lights_slots_between_plans(monkeypatch):
    """memo.SlotMemo: a plan made again (the view moved) takes each light's slots as they were, copies equal to a
    fresh plan's; a light that moved has its slots worked out again, the other light's are kept."""
    from shadow_addon.passes.shadow_map import memo as memo_mod

    scene = _scene("fandisk", lights=(("spot", 45.0, 30.0, 4.0), ("point", 30.0, 120.0, 4.0)))
    world = slots.world_support(scene, lambda mesh: slots.support_points(mesh, lambda pts: np.arange(len(pts))))
    calls = []
    real = memo_mod.light_slots
    monkeypatch.setattr(memo_mod, "light_slots", lambda light, *a: calls.append(light) or real(light, *a))
    memo = memo_mod.SlotMemo()

    def flat(plan):
        return [(s.layer, s.view_proj.tobytes(), s.near, s.far) for ls in plan[1] for s in ls if s is not None]

    first = slots.plan_slots(scene, _settings(), world, memo=memo)
    assert len(calls) == 2
    again = slots.plan_slots(scene, _settings(), world, memo=memo)
    assert len(calls) == 2 and flat(again) == flat(first) == flat(slots.plan_slots(scene, _settings(), world))
    assert again[1][0][0] is not first[1][0][0]  # copies: numbering one plan's layers leaves the other's
    scene.lights[1].position = scene.lights[1].position + 0.5
    moved = slots.plan_slots(scene, _settings(), world, memo=memo)
    assert calls[2:] == [scene.lights[1]] and flat(moved) == flat(slots.plan_slots(scene, _settings(), world))


def test_face_culling_decisions():
    from shadow_addon.passes.shadow_map.caps import face_culling

    scene = _scene("fandisk", lights=(("spot", 45.0, 30.0, 4.0),))
    objs = [o for o in scene.objects if not o.is_floor]
    caps = {True: lambda mesh: np.zeros((0, 3, 3)), False: lambda mesh: None}
    assert face_culling(scene.lights, [objs], _settings(), caps[True]) == [["BACK"]]
    assert face_culling(scene.lights, [objs], _settings(), caps[False]) == [["NONE"]]
    assert face_culling(scene.lights, [objs], _settings(depth_culling=False), caps[True]) == [["NONE"]]
    assert face_culling(scene.lights, [objs], _settings(cull_front=True), caps[True]) == [["FRONT"]]
    inside = scene.lights[0]
    inside.position = scene.center.copy()  # a light inside the mesh's box: never culled
    assert face_culling([inside], [objs], _settings(), caps[True]) == [["NONE"]]


def _vector_area(corners: np.ndarray) -> np.ndarray:
    return np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]).sum(axis=0) / 2.0


def _cone(ring: np.ndarray) -> TriMesh:
    """A surface from an apex below to a closed ``ring`` (N, 2) at z = 1, wound outwards: one hole, the ring."""
    n = len(ring)
    pos = np.vstack([[0.0, 0.0, 0.0], np.c_[ring, np.ones(n)]])
    i = np.arange(n)
    tris = np.stack([np.zeros(n, np.int64), 1 + (i + 1) % n, 1 + i], axis=1)
    return TriMesh(pos, tris.astype(np.int32), name="cone")


def test_hole_caps_close_every_asset_hole():
    """The caps and the mesh form one closed surface (vector area 0), of positive volume, wound outwards."""
    from shadow_addon.passes.shadow_map.caps import hole_caps

    for name in ("stanford-bunny", "teapot"):
        mesh = load_obj(_asset(f"{name}.obj"))[0]
        caps = hole_caps(mesh)
        assert caps is not None and len(caps) > 100, name
        total = _vector_area(mesh.positions[np.asarray(mesh.triangles)].astype(np.float64)) + _vector_area(caps)
        assert np.abs(total).max() < 1e-9 * max(1.0, float(np.abs(_vector_area(caps)).max())), (name, total)
    assert hole_caps(load_obj(_asset("suzanne.obj"))[0]) is None  # a non-manifold edge


def test_a_long_hole_is_capped_in_well_under_a_second():
    """Issue 26: ear clipping took 33 s for 4,000 boundary vertices.  A 5,000-vertex round hole is capped
    by the fan from its centroid: area pi, facing up (out of the cone), in a fraction of a second."""
    import time

    from shadow_addon.passes.shadow_map.caps import hole_caps

    n = 5000
    theta = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    mesh = _cone(np.c_[np.cos(theta), np.sin(theta)] * (1.0 + 0.05 * np.sin(7 * theta))[:, None])
    start = time.perf_counter()
    caps = hole_caps(mesh)
    elapsed = time.perf_counter() - start
    assert elapsed < 0.5, elapsed
    normal = np.cross(caps[:, 1] - caps[:, 0], caps[:, 2] - caps[:, 0])
    assert np.all(normal[:, 2] > 0.0) and np.allclose(caps[..., 2], 1.0)
    want = np.pi * (1.0 + 0.05**2 / 2.0)  # the area of r = 1 + 0.05 sin(7 theta)
    assert np.sum(normal[:, 2]) / 2.0 == pytest.approx(want, rel=1e-4)


def test_a_long_hole_of_another_shape_is_left_uncapped_quickly():
    """A 4,000-vertex C-shaped hole is not star-shaped from its centroid and too long to ear-clip: no caps
    (the mesh is never culled, the maps stay right), decided at once; a short one is ear-clipped."""
    import time

    from shadow_addon.passes.shadow_map.caps import hole_caps, star_fan

    def c_shape(n):
        t = np.linspace(np.radians(40.0), np.radians(320.0), n // 2)
        return np.vstack([np.c_[np.cos(t), np.sin(t)], 0.5 * np.c_[np.cos(t[::-1]), np.sin(t[::-1])]])

    assert star_fan(c_shape(4000)) is None
    start = time.perf_counter()
    assert hole_caps(_cone(c_shape(4000))) is None
    assert time.perf_counter() - start < 0.5
    caps = hole_caps(_cone(c_shape(60)))  # ear clipping: the C's area, facing up
    normal = np.cross(caps[:, 1] - caps[:, 0], caps[:, 2] - caps[:, 0])
    ring = c_shape(60)
    area = 0.5 * np.sum(ring[:, 0] * np.roll(ring[:, 1], -1) - np.roll(ring[:, 0], -1) * ring[:, 1])
    assert np.all(normal[:, 2] > 0.0) and np.sum(normal[:, 2]) / 2.0 == pytest.approx(area)


def test_a_flat_grid_gets_no_caps_quickly():
    """Issue 26: a flat grid's shadow-map render hung in ear clipping.  Its cap would close it with zero
    volume (never culled); that is decided in well under a second for a 300 x 300 grid (1,200 boundary
    vertices)."""
    import time

    from shadow_addon.passes.shadow_map.caps import hole_caps

    n = 300
    x, y = np.meshgrid(np.linspace(-1.0, 1.0, n + 1), np.linspace(-1.0, 1.0, n + 1))
    pos = np.c_[x.ravel(), y.ravel(), np.zeros(x.size)]
    i = (np.arange(n)[None, :] + (n + 1) * np.arange(n)[:, None]).ravel()
    tris = np.concatenate([np.c_[i, i + 1, i + n + 2], np.c_[i, i + n + 2, i + n + 1]]).astype(np.int32)
    start = time.perf_counter()
    assert hole_caps(TriMesh(pos, tris, name="grid")) is None
    assert time.perf_counter() - start < 1.0


@pytest.mark.parametrize("shape", ["ball", "slab", "flat", "few"])
def test_hull_candidates_leave_out_only_points_inside_the_hull(shape):
    """The points ``hull_candidates`` leaves out lie inside the hull of the ones it keeps (no support value in
    any direction is lost), it does leave most interior points out, and a flat or tiny set is kept whole."""
    rng = np.random.default_rng(4)
    if shape == "ball":
        pts = rng.normal(size=(5000, 3))
    elif shape == "slab":  # a merged bucket: small objects over a patch of floor
        pts = np.column_stack([rng.uniform(-5, 5, 4000), rng.uniform(-5, 5, 4000), rng.uniform(0, 0.7, 4000)])
    elif shape == "flat":
        pts = np.column_stack([rng.uniform(-1, 1, (500, 2)), np.zeros(500)]) @ np.linalg.qr(rng.normal(size=(3, 3)))[0]
    else:
        pts = rng.normal(size=(slots.HULL_FILTER_MIN - 1, 3))
    keep = slots.hull_candidates(pts)
    assert np.array_equal(keep, np.unique(keep))
    dirs = rng.normal(size=(4000, 3))
    np.testing.assert_array_equal((pts @ dirs.T).max(axis=0), (pts[keep] @ dirs.T).max(axis=0))
    if shape in ("flat", "few"):
        assert len(keep) == len(pts)
    else:
        assert len(keep) < 0.6 * len(pts)
