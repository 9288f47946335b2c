"""Shadow volumes: adjacency, exactness against the ray-cast oracle, caching, bad input.

Fidelity targets (issue 4), 640x480, per light, over ``light_mask(..., 0.1)``:
interior mismatch <= 0.05 % and mismatch <= 0.5 %, on closed (dodecahedron, fandisk),
open (teapot, bunny) and non-manifold (suzanne) meshes, sun / spot / point lights at
elevations from 15 to 75 degrees, and with the camera on the floor inside the mesh's
shadow looking out.
"""

from __future__ import annotations

import argparse

import numpy as np
import pytest
from conftest import asset, load_scene
from silhouettes import independent_multiplicities

from shadow_addon.core.mesh import TriMesh, load_obj
from shadow_addon.core.scene import Light, SceneObject, camera_from_placement, light_from_placement, light_mask
from shadow_addon.core.view import View, orthographic
from shadow_addon.passes.shadow_volume import build_adjacency, build_adjacency_bmesh
from shadow_addon.reference.metrics import shadow_metrics
from shadow_addon.reference.oracle import Oracle

TECH = "shadow-volume"
W, H = 640, 480
MAX_INTERIOR = 0.0005
MAX_MISMATCH = 0.005


def metrics_per_light(scene, frame):
    """Shadow metrics of every light of a rendered frame against the oracle."""
    oracle = Oracle(scene)
    pos, nor = frame.passes["position"], frame.passes["normal"]
    out = []
    for i, light in enumerate(scene.lights):
        exact = oracle.shadow_visibility(pos, nor, light)
        out.append(shadow_metrics(frame.passes["visibility"][i], exact, light_mask(light, pos, nor, 0.1)))
    return out


def assert_exact(scene, frame, min_shadow=0.005, label=""):
    for i, m in enumerate(metrics_per_light(scene, frame)):
        tag = f"{label} light {i} ({scene.lights[i].type}): {m}"
        assert m["pixels"] > 2000, tag
        assert m["shadowed_fraction"] > min_shadow, tag  # a shadow is really tested
        assert m["interior_mismatch"] <= MAX_INTERIOR, tag
        assert m["mismatch"] <= MAX_MISMATCH, tag


def render(renderer, scene, width=W, height=H, **settings):
    return renderer.render(
        scene, scene.camera.view(width, height), technique=TECH, settings={TECH: settings}, passes=True
    )


# -- adjacency ----------------------------------------------------------------------------------------


def _face_count_per_edge(adj):
    """Faces per unique edge from the records (records of one edge are consecutive)."""
    keys = adj.record_vertices[:, 0].astype(np.int64) * (1 << 32) + adj.record_vertices[:, 1]
    filled = (adj.record_faces >= 0).sum(axis=1)
    uniq, inverse = np.unique(keys, return_inverse=True)
    return uniq, np.bincount(inverse, weights=filled).astype(int)


@pytest.mark.parametrize("name", ["suzanne.obj", "teapot.obj", "dodecahedron.obj"])
def test_adjacency_matches_mesh_edges_and_bmesh(gpu_ready, name):
    mesh, _ = load_obj(asset(name))
    adj = build_adjacency(mesh)
    rep = mesh.report
    assert (adj.open_edges, adj.nonmanifold_edges) == (rep.open_edges, rep.nonmanifold_edges)
    assert adj.edges == rep.edges
    _, counts = _face_count_per_edge(adj)
    assert counts.sum() == 3 * len(adj.caster_faces)  # every corner sits in exactly one record slot
    pairs, bm_counts, _ = build_adjacency_bmesh(mesh)
    edges, _, face_count = mesh.edges
    assert np.array_equal(pairs, edges)
    differ = bm_counts != face_count
    # suzanne holds one face twice (opposite windings): bmesh refuses the copy, so its three
    # edges have one face fewer there; everywhere else the incidence is identical
    assert differ.sum() == (3 if name == "suzanne.obj" else 0)
    assert np.all(face_count[differ] - bm_counts[differ] == 1)


# -- fidelity ------------------------------------------------------------------------------------------

ELEVATIONS = {
    "dodecahedron.obj": (15.0, 45.0, 75.0),
    "teapot.obj": (45.0, 75.0, 15.0),
    "suzanne.obj": (75.0, 15.0, 45.0),
    "fandisk.obj": (30.0, 60.0, 20.0),
    "stanford-bunny.obj": (60.0, 30.0, 70.0),
}


def three_light_scene(name):
    scene = load_scene(name, n_lights=1)
    elev = ELEVATIONS[name]
    scene.lights = [
        light_from_placement("sun", scene.center, scene.radius, elev=elev[0], azim=30.0),
        light_from_placement("spot", scene.center, scene.radius, elev=elev[1], azim=150.0, dist=4.0),
        light_from_placement("point", scene.center, scene.radius, elev=elev[2], azim=260.0, dist=3.5),
    ]
    return scene


@pytest.mark.lts
@pytest.mark.parametrize(
    "name",
    [
        "dodecahedron.obj",
        "teapot.obj",
        "suzanne.obj",
        pytest.param("fandisk.obj", marks=pytest.mark.slow),
        pytest.param("stanford-bunny.obj", marks=pytest.mark.slow),
    ],
)
def test_matches_oracle_sun_spot_point(renderer, name):
    scene = three_light_scene(name)
    frame = render(renderer, scene)
    assert not np.isnan(frame.color).any()
    assert_exact(scene, frame, label=name)
    modes = frame.info[TECH]["caster_modes"]
    assert modes == (["front"] if name in ("dodecahedron.obj", "fandisk.obj") else ["both"])


def umbra_camera(scene, light):
    """A camera on the floor inside the mesh's shadow of ``light``, looking out along the shadow."""
    from mathutils import Vector

    oracle = Oracle(scene)
    away = light.direction if light.type == "sun" else scene.center - light.position
    h = np.array([away[0], away[1], 0.0])
    h /= np.linalg.norm(h)
    for dist in (0.9, 1.1, 0.7, 1.3, 0.5):
        pos = scene.center + h * dist * scene.radius
        pos[2] = 0.08 * scene.radius
        to_light = -light.direction if light.type == "sun" else light.position - pos
        to_light = to_light / np.linalg.norm(to_light)
        if oracle.tree.ray_cast(Vector(pos), Vector(to_light))[0] is not None:
            target = pos + h * 3.0 * scene.radius - np.array([0.0, 0.0, 0.5 * scene.radius])
            return camera_from_placement(scene.center, scene.radius, pos=pos, target=target, fov=70.0)
    raise AssertionError("no floor point in the umbra found")


@pytest.mark.parametrize(
    "name,light_type,elev",
    [
        ("dodecahedron.obj", "sun", 40.0),
        ("teapot.obj", "point", 30.0),
        ("suzanne.obj", "spot", 55.0),
        pytest.param("dodecahedron.obj", "point", 60.0, marks=pytest.mark.slow),
        pytest.param("teapot.obj", "spot", 45.0, marks=pytest.mark.slow),
        pytest.param("suzanne.obj", "sun", 25.0, marks=pytest.mark.slow),
    ],
)
def test_camera_inside_shadow(renderer, name, light_type, elev):
    scene = load_scene(name, n_lights=1)
    light = light_from_placement(light_type, scene.center, scene.radius, elev=elev, azim=40.0, dist=4.0, angle=80.0)
    scene.lights = [light]
    scene.camera = umbra_camera(scene, light)
    frame = render(renderer, scene)
    # the floor right in front of the camera is in shadow: the count starts inside a volume
    assert_exact(scene, frame, min_shadow=0.05, label=f"{name} camera in umbra")


def test_orthographic_and_mirrored_object(renderer):
    scene = three_light_scene("suzanne.obj")
    obj = scene.objects[0]
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0])
    obj.matrix = mirror @ obj.matrix  # negative determinant: winding flips in the world
    cam = scene.camera.view(320, 240)
    view = View(320, 240, cam.view_matrix, orthographic(-2.2, 2.2, -1.65, 1.65, 0.1, 40.0))
    frame = renderer.render(scene, view, technique=TECH, passes=True)
    for i, m in enumerate(metrics_per_light(scene, frame)):
        assert m["shadowed_fraction"] > 0.005 and m["interior_mismatch"] <= MAX_INTERIOR, (i, m)
        assert m["mismatch"] <= MAX_MISMATCH, (i, m)


def test_front_and_both_agree_on_closed_mesh(renderer):
    scene = three_light_scene("dodecahedron.obj")
    a = render(renderer, scene, 320, 240, casters="front").passes["visibility"]
    b = render(renderer, scene, 320, 240, casters="both").passes["visibility"]
    assert np.array_equal(a, b)
    assert (a < 0.5).mean() > 0.01


def test_degenerate_triangles_do_not_flip_counts(renderer):
    scene = three_light_scene("suzanne.obj")
    clean = render(renderer, scene, 320, 240, debug=True)
    mesh = scene.objects[0].mesh
    nv = len(mesh.positions)
    t = mesh.triangles
    # repeated vertices, a collinear sliver (midpoint of an edge) and a NaN vertex, glued onto real edges
    mid = (mesh.positions[t[:50, 0]] + mesh.positions[t[:50, 1]]) / 2.0
    positions = np.vstack([mesh.positions, mid, [[np.nan, np.nan, np.nan]]])
    extra = np.concatenate(
        [
            np.stack([t[:50, 0], t[:50, 0], t[:50, 1]], axis=1),
            np.stack([t[:50, 0], t[:50, 1], nv + np.arange(50)], axis=1),
            np.stack([t[:50, 1], t[:50, 2], np.full(50, nv + 50)], axis=1),
        ]
    )
    dirty = TriMesh(positions, np.vstack([t, extra]), name="dirty")
    scene.objects[0] = SceneObject(dirty, scene.objects[0].matrix)
    frame = render(renderer, scene, 320, 240, debug=True)
    assert not np.isnan(frame.color).any()
    assert np.array_equal(frame.passes["sv_count"], clean.passes["sv_count"])
    assert any("150 degenerate or non-finite" in w for w in frame.warnings)


# -- caching and settings ---------------------------------------------------------------------------------


def test_second_frame_rebuilds_nothing_and_settings_are_uniforms(renderer):
    scene = three_light_scene("teapot.obj")
    render(renderer, scene, 160, 120)
    before = dict(renderer.resources.stats)
    render(renderer, scene, 160, 120)
    render(renderer, scene, 160, 120, bias=5e-4, casters="both")
    after = dict(renderer.resources.stats)
    assert after.get("sv_mesh_built", 0) == before.get("sv_mesh_built", 0) > 0


@pytest.mark.lts
def test_many_lights_layers_are_independent(renderer):
    scene = load_scene(
        "teapot.obj",
        n_lights=8,
    )
    frame = render(renderer, scene, 160, 120)
    vis = frame.passes["visibility"]
    assert vis.shape == (8, 120, 160) and set(np.unique(vis)) <= {0.0, 1.0}
    shadow_masks = [(v < 0.5) for v in vis]
    assert all(m.mean() > 0.002 for m in shadow_masks)
    assert len({m.tobytes() for m in shadow_masks}) == 8  # every light has its own shadow


def test_debug_outputs(renderer):
    scene = three_light_scene("dodecahedron.obj")
    frame = render(renderer, scene, 160, 120, debug=True)
    counts, img = frame.passes["sv_count"], frame.images["volumes"]
    assert counts.shape == (3, 120, 160) and img.shape == (120, 160, 3)
    assert np.array_equal(counts, np.round(counts))  # exact integer counts
    assert np.array_equal(np.abs(counts) > 0.5, frame.passes["visibility"] < 0.5)
    assert np.isfinite(img).all() and img.max() > 0.2


def test_cli_arguments_and_validation():
    from shadow_addon.render.registry import REGISTRY

    cls = REGISTRY[TECH]
    parser = argparse.ArgumentParser()
    cls.add_arguments(parser)
    assert cls.settings_from_args(parser.parse_args([])) == {}
    args = parser.parse_args(["--sv-bias", "0.001", "--sv-casters", "both", "--sv-debug"])
    assert cls.settings_from_args(args) == {"bias": 0.001, "casters": "both", "debug": True}
    assert cls.resolve({})["casters"] == "auto"
    for bad, word in (({"bias": -1.0}, "bias"), ({"bias": float("nan")}, "bias"), ({"casters": "x"}, "casters")):
        with pytest.raises(ValueError, match=word) as exc:
            cls.resolve(bad)
        assert "\n" not in str(exc.value)
    with pytest.raises(ValueError, match="unknown settings"):
        cls.resolve({"kernel": 4})


# -- bad input ----------------------------------------------------------------------------------------------


def test_point_light_at_a_vertex_and_on_the_surface(renderer):
    scene = load_scene("dodecahedron.obj", n_lights=1)
    obj = scene.objects[0]
    wp = obj.world_positions()
    top = wp[np.argmax(wp[:, 2])]
    face = wp[obj.mesh.triangles[0]].mean(axis=0)
    scene.lights = [Light("point", top, scene.center - top, energy=2.0)]
    frame = render(renderer, scene, 320, 240)
    assert not np.isnan(frame.color).any() and not np.isnan(frame.passes["visibility"]).any()
    m = metrics_per_light(scene, frame)[0]
    assert m["interior_mismatch"] <= MAX_INTERIOR and m["mismatch"] <= MAX_MISMATCH, m
    # exactly on a face: the oracle's grazing rays are unreliable there, so check the two sides instead
    scene.lights = [Light("point", face, scene.center - face, energy=2.0)]
    frame = render(renderer, scene, 320, 240)
    vis = frame.passes["visibility"][0]
    assert not np.isnan(frame.color).any() and set(np.unique(vis)) <= {0.0, 1.0}
    pos = frame.passes["position"]
    n = obj.matrix[:3, :3] @ obj.mesh.face_normals[0]
    n /= np.linalg.norm(n)
    side = np.einsum("hwc,c->hw", np.nan_to_num(pos - face), n)
    floor = np.isfinite(pos[..., 0]) & (np.abs(pos[..., 2]) < 1e-4)
    dist = np.linalg.norm(np.nan_to_num(pos - face), axis=-1)
    outer, inner = floor & (side > 0.2 * dist), floor & (side < -0.2 * dist)
    assert outer.sum() > 100 and inner.sum() > 100
    assert vis[outer].min() == 1.0 and vis[inner].max() == 0.0


@pytest.mark.parametrize("name", ["dodecahedron.obj", "teapot.obj"])
def test_light_inside_the_mesh(renderer, name):
    scene = load_scene(name, n_lights=1)
    scene.lights = [Light("point", scene.center, (0.0, 0.0, -1.0), energy=2.0)]
    frame = render(renderer, scene, 320, 240)
    assert frame.info[TECH]["caster_modes"] == ["both"]  # auto leaves the closed-mesh path
    assert not np.isnan(frame.color).any()
    m = metrics_per_light(scene, frame)[0]
    assert m["pixels"] > 1000 and m["mismatch"] <= MAX_MISMATCH, m


def test_nan_mesh_renders(renderer):
    scene = load_scene("dodecahedron.obj", n_lights=2)
    mesh = scene.objects[0].mesh
    positions = mesh.positions.copy()
    positions[0] = np.nan
    scene.objects[0] = SceneObject(TriMesh(positions, mesh.triangles, name="nan"), scene.objects[0].matrix)
    frame = render(renderer, scene, 160, 120)
    assert not np.isnan(frame.color).any() and not np.isnan(frame.passes["visibility"]).any()
    assert frame.warnings


def test_face_sign_pass_matches_numpy(renderer):
    """Every face's s(t) lands in its own texel of the sign texture, equal to the float64 sign."""
    from shadow_addon.core import gpu_util

    scene = three_light_scene("suzanne.obj")
    scene.lights = scene.lights[2:]  # the point light: the sign texture holds the last light drawn
    render(renderer, scene, 64, 48, method="all-edges")
    obj = scene.objects[0]
    vm = renderer.resources.cache("sv_mesh_gpu", obj.mesh.key, lambda: None)
    signs = gpu_util.read_texture(vm.signs, flip=False).reshape(-1)[: vm.n_faces]
    light = np.linalg.inv(obj.matrix) @ np.append(scene.lights[0].position, 1.0)
    planes = vm.adjacency.planes
    side = planes[:, :3] @ light[:3] - planes[:, 3]
    expected = np.where(np.abs(planes[:, :3]).sum(axis=1) == 0, 0.0, np.sign(side))
    clear = np.abs(side) > 1e-3
    assert clear.sum() > 0.9 * vm.n_faces
    assert np.array_equal(signs[clear], expected[clear])
    assert set(np.unique(signs)) <= {-1.0, 0.0, 1.0} and (signs == 0).sum() == vm.adjacency.dropped_faces


def test_two_casters_and_a_flattened_object(renderer):
    """Objects shadow each other; an object scaled to zero casts nothing and warns, never crashes."""
    scene = three_light_scene("teapot.obj")
    obj = scene.objects[0]
    second = SceneObject(obj.mesh, np.diag([0.6, 0.6, 0.6, 1.0]) @ obj.matrix)
    second.matrix[:3, 3] += [1.3, -0.6, 0.0]
    scene.objects.append(second)
    frame = render(renderer, scene, 320, 240)
    for i, m in enumerate(metrics_per_light(scene, frame)):
        assert m["shadowed_fraction"] > 0.005 and m["interior_mismatch"] <= MAX_INTERIOR, (i, m)
        assert m["mismatch"] <= MAX_MISMATCH, (i, m)
    flat = SceneObject(obj.mesh, np.diag([1.0, 1.0, 0.0, 1.0]) @ obj.matrix)
    scene.objects = [scene.objects[-1], flat, scene.objects[1]]
    frame = render(renderer, scene, 160, 120)
    assert not np.isnan(frame.color).any()
    assert any("singular" in w for w in frame.warnings)


def test_free_and_render_again(renderer):
    scene = three_light_scene("suzanne.obj")
    before = render(renderer, scene, 160, 120).passes["visibility"]
    renderer.technique(TECH).free()
    after = render(renderer, scene, 160, 120).passes["visibility"]
    assert np.array_equal(before, after) and (before < 0.5).mean() > 0.01


def test_duplicates_sharing_one_mesh_each_get_their_own_silhouette(renderer):
    """Blender's Shift+D / Alt+D copies share a mesh (and its cached GPU data): each copy must
    still be extruded with the face signs seen from its own place."""
    scene = load_scene("dodecahedron.obj")
    obj = scene.objects[0]
    left, right = (SceneObject(obj.mesh, obj.matrix.copy()) for _ in range(2))
    left.matrix[0, 3] -= 1.6
    right.matrix[0, 3] += 1.6
    scene.objects = [left, right, scene.objects[1]]
    scene.lights = [light_from_placement("point", scene.center, scene.radius, elev=70, azim=90, dist=2.2)]
    scene.camera = camera_from_placement(scene.center, scene.radius, elev=35, azim=-90, dist=7.0)
    frame = render(renderer, scene, 320, 240)
    (m,) = metrics_per_light(scene, frame)
    assert m["shadowed_fraction"] > 0.01
    assert m["interior_mismatch"] <= MAX_INTERIOR and m["mismatch"] <= MAX_MISMATCH, m


def test_uniform_blocks_of_removed_lights_are_released(renderer):
    scene = three_light_scene("dodecahedron.obj")
    render(renderer, scene, 64, 48)
    tech = renderer.technique(TECH)
    assert {k[1] for k in tech._ubos} == {0, 1, 2}
    scene.lights = scene.lights[:1]
    render(renderer, scene, 64, 48)
    assert {k[1] for k in tech._ubos} == {0}


# -- the silhouette method ------------------------------------------------------------------------------


def independent_silhouette_edges(mesh, matrix, light, front: bool) -> tuple[int, int, float]:
    """(edges with a non-zero multiplicity, faces that cast, smallest |plane side| / tolerance) from the
    triangles alone, by the unit tier's independent counter (winding normals in mesh space, each unique
    edge's m = sum of d(t) s(t)) with the light brought into mesh space here."""
    inv = np.linalg.inv(matrix)
    if light.type == "sun":
        lo = inv[:3, :3] @ -light.direction
        light_obj = np.append(lo / np.linalg.norm(lo), 0.0)
    else:
        light_obj = np.append((inv @ np.append(light.position, 1.0))[:3], 1.0)
    m, s, clearance = independent_multiplicities(mesh, light_obj, front)
    return sum(1 for k in m.values() if k), int(np.count_nonzero(s)), clearance


@pytest.mark.parametrize("name", ["dodecahedron.obj", "teapot.obj"])
def test_quads_per_light_are_the_silhouette_edges(renderer, name):
    scene = three_light_scene(name)
    obj = scene.objects[0]
    assert obj.mesh.report.nonmanifold_edges == 0  # one record per edge: edges and quads count alike
    frame = render(renderer, scene, 160, 120)
    info = frame.info[TECH]
    front = info["caster_modes"] == ["front"]
    assert info["method"] == "silhouette" and info["counting_per_light"] == ["z-pass"] * 3
    for i, light in enumerate(scene.lights):
        quads, _, clearance = independent_silhouette_edges(obj.mesh, obj.matrix, light, front)
        assert clearance > 1.5  # no face is within the edge-on tolerance: it decides nothing here
        assert info["volume_quads_per_light"][i] == quads > 0, (i, info["volume_quads_per_light"], quads)
        assert info["caps_per_light"][i] == 0  # z-pass: no caps
    # z-fail draws the same quads, and a near and a far cap per face that casts
    frame = render(renderer, scene, 160, 120, counting="z-fail")
    info = frame.info[TECH]
    assert info["counting_per_light"] == ["z-fail"] * 3
    for i, light in enumerate(scene.lights):
        quads, casting, _ = independent_silhouette_edges(obj.mesh, obj.matrix, light, front)
        assert (info["volume_quads_per_light"][i], info["caps_per_light"][i]) == (quads, 2 * casting)
    # the all-edges path instances every record
    info = render(renderer, scene, 160, 120, method="all-edges").info[TECH]
    assert info["volume_quads_per_light"] == [obj.mesh.report.edges] * 3


def test_zpass_for_an_outside_camera_zfail_inside_a_volume(renderer):
    scene = load_scene("teapot.obj", n_lights=1)
    light = light_from_placement("point", scene.center, scene.radius, elev=30.0, azim=40.0, dist=4.0)
    scene.lights = [light]
    frame = render(renderer, scene, 160, 120)
    assert frame.info[TECH]["counting_per_light"] == ["z-pass"]
    assert frame.info[TECH]["caps_per_light"] == [0]
    scene.camera = umbra_camera(scene, light)
    frame = render(renderer, scene, 160, 120)
    assert frame.info[TECH]["counting_per_light"] == ["z-fail"]
    assert frame.info[TECH]["caps_per_light"][0] > 0
    # orthographic views have no near plane to start z-pass from
    cam = scene.camera.view(160, 120)
    view = View(160, 120, cam.view_matrix, orthographic(-2.2, 2.2, -1.65, 1.65, 0.1, 40.0))
    frame = renderer.render(scene, view, technique=TECH)
    assert frame.info[TECH]["counting_per_light"] == ["z-fail"]


MESHES = ["dodecahedron.obj", "teapot.obj", "suzanne.obj"]  # closed, open, non-manifold


@pytest.mark.parametrize("name", MESHES)
def test_silhouette_and_all_edges_agree(renderer, name):
    """Silhouette with z-fail is bit for bit the all-edges path (counts too); with z-pass and clipping the
    visibility is the same but for pixels exactly on a volume edge, where rounding decides."""
    scene = three_light_scene(name)
    scene.lights[1] = light_from_placement("point", scene.center, scene.radius, elev=20.0, azim=100.0, dist=2.5)
    old = render(renderer, scene, 320, 240, method="all-edges", debug=True)
    zfail = render(renderer, scene, 320, 240, counting="z-fail", debug=True)
    auto = render(renderer, scene, 320, 240, debug=True)
    assert auto.info[TECH]["counting_per_light"] == ["z-pass"] * 3
    assert (old.passes["visibility"] < 0.5).mean() > 0.02
    assert np.array_equal(zfail.passes["visibility"], old.passes["visibility"])
    assert np.array_equal(zfail.passes["sv_count"], old.passes["sv_count"])
    differ = auto.passes["visibility"] != old.passes["visibility"]
    assert differ.sum() <= 4, differ.sum(axis=(1, 2))


@pytest.mark.parametrize(
    "name,light_type,elev",
    [("dodecahedron.obj", "sun", 40.0), ("teapot.obj", "point", 30.0), ("suzanne.obj", "spot", 55.0)],
)
def test_silhouette_and_all_edges_agree_inside_the_umbra(renderer, name, light_type, elev):
    scene = load_scene(name, n_lights=1)
    light = light_from_placement(light_type, scene.center, scene.radius, elev=elev, azim=40.0, dist=4.0, angle=80.0)
    scene.lights = [light]
    scene.camera = umbra_camera(scene, light)
    old = render(renderer, scene, 320, 240, method="all-edges")
    new = render(renderer, scene, 320, 240)
    assert new.info[TECH]["counting_per_light"] == ["z-fail"]
    assert np.array_equal(new.passes["visibility"], old.passes["visibility"])


def test_mirrored_duplicates_in_perspective(renderer):
    """Two copies of one mesh, one mirrored: each gets its own signs (orientation) on the CPU path."""
    scene = three_light_scene("suzanne.obj")
    obj = scene.objects[0]
    left = SceneObject(obj.mesh, obj.matrix.copy())
    right = SceneObject(obj.mesh, np.diag([-1.0, 1.0, 1.0, 1.0]) @ obj.matrix)
    left.matrix[0, 3] -= 1.2
    right.matrix[0, 3] += 1.2
    scene.objects = [left, right, scene.objects[1]]
    frame = render(renderer, scene, 320, 240)
    old = render(renderer, scene, 320, 240, method="all-edges")
    assert (frame.passes["visibility"] != old.passes["visibility"]).sum() <= 4
    for i, m in enumerate(metrics_per_light(scene, frame)):
        assert m["shadowed_fraction"] > 0.005 and m["interior_mismatch"] <= MAX_INTERIOR, (i, m)
        assert m["mismatch"] <= MAX_MISMATCH, (i, m)


@pytest.mark.parametrize("method", ["silhouette", "all-edges"])
def test_debug_outputs_of_both_methods(renderer, method):
    scene = three_light_scene("teapot.obj")
    frame = render(renderer, scene, 160, 120, debug=True, method=method)
    counts, img = frame.passes["sv_count"], frame.images["volumes"]
    assert np.array_equal(np.abs(counts) > 0.5, frame.passes["visibility"] < 0.5)
    assert np.isfinite(img).all() and img.max() > 0.2


def test_zpass_and_zfail_objects_in_one_light(renderer):
    """Each object's volumes are closed on their own, so one light may count one object z-fail (the
    camera in its umbra) and another z-pass: the sum is still exact."""
    scene = load_scene("teapot.obj", n_lights=1)
    light = light_from_placement("point", scene.center, scene.radius, elev=30.0, azim=40.0, dist=4.0)
    scene.lights = [light]
    scene.camera = umbra_camera(scene, light)
    obj = scene.objects[0]
    second = SceneObject(obj.mesh, np.diag([0.5, 0.5, 0.5, 1.0]) @ obj.matrix)
    second.matrix[:3, 3] += [-2.0, -2.0, 0.0]
    scene.objects.append(second)
    frame = render(renderer, scene, 320, 240)
    assert frame.info[TECH]["counting_per_light"] == ["mixed"]
    old = render(renderer, scene, 320, 240, method="all-edges")
    assert (frame.passes["visibility"] != old.passes["visibility"]).sum() <= 4
    (m,) = metrics_per_light(scene, frame)
    assert m["interior_mismatch"] <= MAX_INTERIOR and m["mismatch"] <= MAX_MISMATCH, m


# -- camera-only redraws --------------------------------------------------------------------------------


def _orbit_camera(scene, azim: float, elev: float = 25.0, dist: float = 3.2):
    a, e = np.radians(azim), np.radians(elev)
    pos = scene.center + dist * scene.radius * np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    return camera_from_placement(scene.center, scene.radius, pos=pos, target=scene.center, fov=50.0)


def _fresh(scene, width, height, **settings):
    """The same frame from a new renderer (nothing kept from earlier frames)."""
    from shadow_addon.render.renderer import Renderer

    r = Renderer()
    try:
        return render(r, scene, width, height, **settings)
    finally:
        r.free()


def test_camera_only_redraw_reuses_every_light_space_volume(renderer):
    """Orbiting the camera plans no silhouette and uploads no volume batch; the pictures equal a fresh
    renderer's, also when the camera walks into a shadow (z-pass -> z-fail for that light)."""
    scene = three_light_scene("teapot.obj")
    scene.camera = _orbit_camera(scene, 10.0)
    tech = renderer.technique(TECH)
    first = render(renderer, scene, 160, 120).info[TECH]
    assert first["volumes_planned"] == 3 and first["volumes_reused"] == 0 and first["batches_built"] > 0
    built = tech.counters["batches_built"]
    for azim in (14.0, 18.0):  # an orbit step
        scene.camera = _orbit_camera(scene, azim)
        frame = render(renderer, scene, 160, 120)
        info = frame.info[TECH]
        assert (info["volumes_planned"], info["volumes_reused"], info["batches_built"]) == (0, 3, 0)
        assert info["counting_per_light"] == first["counting_per_light"]
        fresh = _fresh(scene, 160, 120)
        assert np.array_equal(frame.passes["visibility"], fresh.passes["visibility"])
        assert np.array_equal(frame.color, fresh.color)
    assert tech.counters["batches_built"] == built
    # into the umbra of the point light: that light switches to z-fail, its volumes are still not re-planned
    scene.camera = umbra_camera(scene, scene.lights[2])
    frame = render(renderer, scene, 160, 120)
    info = frame.info[TECH]
    assert "z-fail" in info["counting_per_light"] and (info["volumes_planned"], info["volumes_reused"]) == (0, 3)
    assert info["batches_built"] > 0  # the capped set, made once
    fresh = _fresh(scene, 160, 120)
    assert np.array_equal(frame.passes["visibility"], fresh.passes["visibility"])
    assert info["caps_per_light"] == fresh.info[TECH]["caps_per_light"]
    # a moved light or object, or another casters setting, plans again (only what changed)
    scene.lights[0] = light_from_placement("sun", scene.center, scene.radius, elev=50.0, azim=35.0)
    info = render(renderer, scene, 160, 120).info[TECH]
    assert (info["volumes_planned"], info["volumes_reused"]) == (1, 2)
    scene.objects[0].matrix = scene.objects[0].matrix @ np.diag([1.0, 1.0, 1.1, 1.0])
    frame = render(renderer, scene, 160, 120)
    assert (frame.info[TECH]["volumes_planned"], frame.info[TECH]["volumes_reused"]) == (3, 0)
    assert np.array_equal(frame.passes["visibility"], _fresh(scene, 160, 120).passes["visibility"])
    info = render(renderer, scene, 160, 120, casters="both").info[TECH]
    assert (info["volumes_planned"], info["volumes_reused"]) == (3, 0)


def test_soft_light_samples_are_each_reused(renderer):
    scene = load_scene("suzanne.obj", n_lights=1)
    light = light_from_placement("point", scene.center, scene.radius, elev=45.0, azim=30.0, dist=4.0)
    light.radius = 0.2 * scene.radius
    scene.lights = [light]
    scene.camera = _orbit_camera(scene, 0.0)
    render(renderer, scene, 120, 90, samples=4)
    scene.camera = _orbit_camera(scene, 5.0)
    frame = render(renderer, scene, 120, 90, samples=4)
    assert (frame.info[TECH]["volumes_planned"], frame.info[TECH]["volumes_reused"]) == (0, 4)
    assert np.array_equal(frame.passes["visibility"], _fresh(scene, 120, 90, samples=4).passes["visibility"])
