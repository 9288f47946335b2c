"""Mesh model: OBJ loading (the project's own reader), welding, axis conversion, manifold report, Blender objects."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import asset

from shadow_addon.core.mesh import MeshError, load_obj, weld

# counts from assets/README.md (after welding)
EXPECTED = {
    "dodecahedron.obj": dict(triangles=36, open_edges=0, nonmanifold_edges=0, closed=True),
    "spot.obj": dict(triangles=5856, open_edges=0, nonmanifold_edges=0, closed=True, vertices=2930),
    "fandisk.obj": dict(triangles=12946, open_edges=0, nonmanifold_edges=0, closed=True),
    "rocker-arm.obj": dict(triangles=20088, open_edges=0, nonmanifold_edges=0, closed=True),
    "stanford-bunny.obj": dict(triangles=69451, open_edges=223, nonmanifold_edges=0, closed=False),
    "teapot.obj": dict(triangles=6320, open_edges=160, nonmanifold_edges=0, closed=False),
    "suzanne.obj": dict(triangles=968, open_edges=42, nonmanifold_edges=1, closed=False),
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_manifold_report_matches_asset_readme(name):
    mesh, _ = load_obj(asset(name))
    report = mesh.report.as_dict()
    for key, value in EXPECTED[name].items():
        assert report[key] == value, (name, key, report)
    assert report["degenerate_triangles"] == 0


def test_uv_seams_do_not_split_and_duplicates_weld():
    """The reader indexes ``v`` lines (spot's 3225 ``vt`` do not split its 2930 positions, as trimesh's
    reader did); positions the file repeats are still welded and unused ones dropped (the bunny's 35947
    ``v`` lines)."""
    from shadow_addon.core.obj_reader import parse

    with open(asset("spot.obj"), "rb") as fh:
        raw = parse(fh.read())
    assert len(raw.positions) == 2930
    mesh, _ = load_obj(asset("spot.obj"))
    assert len(mesh.positions) == 2930 and mesh.report.closed
    with open(asset("stanford-bunny.obj"), "rb") as fh:
        assert len(parse(fh.read()).positions) == 35947
    assert len(load_obj(asset("stanford-bunny.obj"))[0].positions) == 34834


def test_ngons_are_triangulated(tmp_path):
    p = tmp_path / "mixed.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 1.5 0\nf 1 2 3 5 4\nf 1 2 4\n")
    mesh, _ = load_obj(str(p))
    assert mesh.triangles.shape == (4, 3)


def test_y_up_is_converted_like_blenders_importer(tmp_path):
    p = tmp_path / "tri.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 2\nf 1 2 3\n")
    mesh, axes = load_obj(str(p))
    world = mesh.positions @ axes[:3, :3].T
    # Blender's OBJ import (forward -Z, up Y): (x, y, z) -> (x, -z, y)
    np.testing.assert_allclose(world[2], [0.0, -2.0, 1.0])
    _, keep = load_obj(str(p), keep_axes=True)
    np.testing.assert_allclose(keep, np.eye(4))


def test_weld_merges_coincident_positions_only():
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])
    tris = np.array([[0, 1, 2], [3, 5, 4]])
    p, t = weld(pos, tris)
    assert len(p) == 4
    assert t.tolist() == [[0, 1, 2], [1, 3, 2]]


def test_degenerate_triangles_are_reported(tmp_path):
    p = tmp_path / "deg.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\n")  # second face is collinear
    mesh, _ = load_obj(str(p))
    assert mesh.report.degenerate_triangles == 1
    assert mesh.report.open_edges == 4  # (1,2) shared, 2 + 2 other open edges


@pytest.mark.parametrize(
    "content, problem",
    [
        (None, "no such file"),
        ("", "empty"),
        (b"\x00\x01\x02binary\xff" * 10, "binary"),
        ("v 0 0 0\nv 1 0 0\n", "no faces"),
        ("v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "NaN or infinite"),
        ("v inf 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "NaN or infinite"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "line 4: face refers to vertex 9, but the file has 3 vertices"),
    ],
)
def test_bad_obj_files_raise_one_line_naming_the_file(tmp_path, content, problem):
    p = tmp_path / "bad.obj"
    if content is not None:
        p.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(MeshError) as info:
        load_obj(str(p))
    msg = str(info.value)
    assert str(p) in msg and problem in msg and "\n" not in msg


def test_directory_is_rejected(tmp_path):
    with pytest.raises(MeshError, match="is a directory"):
        load_obj(str(tmp_path))


def test_blender_object_uses_evaluated_mesh(gpu_ready):
    import bpy

    from shadow_addon.bridge.sync import from_blender_object

    me = bpy.data.meshes.new("cube_t")
    verts = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    me.from_pydata(verts, [], faces)
    obj = bpy.data.objects.new("cube_t", me)
    bpy.context.scene.collection.objects.link(obj)
    try:
        mod = obj.modifiers.new("sub", "SUBSURF")
        mod.levels = 1
        mesh = from_blender_object(obj, bpy.context.evaluated_depsgraph_get())
        assert mesh.report.triangles == 6 * 4 * 2  # subdivided once: modifiers applied
        assert mesh.report.closed
    finally:
        bpy.data.objects.remove(obj)
        bpy.data.meshes.remove(me)


def test_shading_normals_keep_flat_faces_flat_and_scans_smooth():
    dodeca, _ = load_obj(asset("dodecahedron.obj"))
    cn = dodeca.corner_normals
    np.testing.assert_allclose(cn, np.repeat(dodeca.face_normals[:, None], 3, axis=1), atol=1e-12)
    bunny, _ = load_obj(asset("stanford-bunny.obj"))
    smooth = np.all(np.abs(bunny.corner_normals - bunny.vertex_normals[bunny.triangles]) < 1e-12, axis=(1, 2))
    assert smooth.mean() > 0.9


def test_edge_face_count_lookup():
    mesh, _ = load_obj(asset("suzanne.obj"))
    edges, _, counts = mesh.edges
    picks = np.array([np.argmax(counts), np.argmin(counts), 0])
    got = mesh.edge_face_count(edges[picks][:, ::-1])  # either vertex order
    assert got.tolist() == counts[picks].tolist() and got[0] > 2 and got[1] == 1  # non-manifold, open
    assert mesh.edge_face_count(np.array([[0, 0]])).tolist() == [0]  # not an edge
