"""Issue 25: PLY, STL, OFF and glTF/GLB meshes through trimesh; a Python without trimesh keeps OBJ and says why."""

from __future__ import annotations

import hashlib
import json
import os
import struct

import numpy as np
import pytest
from conftest import ASSETS, asset, render_without_trimesh

from shadow_addon import cli
from shadow_addon.core import mesh_formats
from shadow_addon.core.mesh import READER_VERSION, MeshError, load_obj

trimesh = pytest.importorskip("trimesh")  # the project's venv installs it (requirements.txt)


def run_cli(args, capsys):
    code = cli.main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def spot():
    """The spot test mesh as the OBJ reader loads it (welded, raw coordinates)."""
    return load_obj(asset("spot.obj"))[0]


def _export(mesh, path, **kw):
    tm = trimesh.Trimesh(mesh.positions, mesh.triangles, process=False)
    if kw.pop("normals", False):
        tm.vertex_normals = mesh.vertex_normals
    if "colors" in kw:
        tm.visual.vertex_colors = kw.pop("colors")
    kind = os.path.splitext(str(path))[1][1:]
    if kind == "ply":
        data = trimesh.exchange.ply.export_ply(tm, **kw)
    elif kind == "stl" and kw.pop("ascii", False):
        data = trimesh.exchange.stl.export_stl_ascii(tm).encode()
    else:
        data = tm.export(file_type=kind, **kw)
    open(path, "wb").write(data if isinstance(data, bytes) else data.encode())
    return str(path)


@pytest.mark.parametrize(
    "name, kw",
    [
        ("m.ply", {"encoding": "binary", "vertex_normal": True, "normals": True}),
        ("m.ply", {"encoding": "ascii"}),
        ("m.stl", {}),
        ("m.stl", {"ascii": True}),
        ("m.off", {}),
        ("m.glb", {"include_normals": True, "normals": True}),
    ],
)
def test_each_format_loads_the_same_welded_surface_as_the_obj(tmp_path, spot, name, kw):
    path = _export(spot, tmp_path / name, **kw)
    mesh, axes = load_obj(path)
    kind = name.rsplit(".", 1)[1]
    data = open(path, "rb").read()
    identity = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest(), "reader": READER_VERSION}
    assert mesh.source == {"type": "obj", "path": os.path.abspath(path), "format": kind, **identity}
    assert mesh.triangles.shape == spot.triangles.shape and mesh.report == spot.report  # STL's soup welded too
    np.testing.assert_allclose(mesh.positions[mesh.triangles], spot.positions[spot.triangles], atol=1e-6)
    if kw.get("normals"):  # the file's normals shade the mesh, per corner
        want = spot.vertex_normals[spot.triangles]
        np.testing.assert_allclose(mesh.normals, want, atol=1e-5)
    else:
        assert mesh.normals is None
    # glTF is Y-up by its specification (turned Z-up like OBJ); PLY, STL and OFF keep their axes as Blender does
    assert np.allclose(axes, load_obj(asset("spot.obj"))[1] if kind == "glb" else np.eye(4))
    assert np.allclose(load_obj(path, keep_axes=True)[1], np.eye(4))


def test_vertex_colours_are_read_as_srgb(tmp_path, spot):
    rgba = np.zeros((len(spot.positions), 4), np.uint8)
    rgba[:, 0], rgba[:, 3] = 188, 255  # sRGB 188 = linear 0.5
    mesh, _ = load_obj(_export(spot, tmp_path / "c.ply", colors=rgba))
    assert mesh.colors.shape == (len(mesh.positions), 3)
    np.testing.assert_allclose(mesh.colors[:, 0], 0.5029, atol=1e-3)
    assert np.all(mesh.colors[:, 1:] == 0)


def test_glb_node_transforms_place_the_mesh(tmp_path, spot):
    scene = trimesh.Scene()
    tm = trimesh.Trimesh(spot.positions, spot.triangles, process=False)
    moved = np.eye(4)
    moved[:3, 3] = (5.0, 0.0, 0.0)
    scene.add_geometry(tm, transform=moved)
    path = tmp_path / "moved.glb"
    path.write_bytes(scene.export(file_type="glb"))
    mesh, _ = load_obj(str(path), keep_axes=True)
    np.testing.assert_allclose(mesh.bounds[0], spot.bounds[0] + (5, 0, 0), atol=1e-6)


def _broken_files(folder, spot) -> dict[str, tuple[str, str]]:
    ply = open(_export(spot, folder / "whole.ply", encoding="binary"), "rb").read()
    stl = open(_export(spot, folder / "whole.stl"), "rb").read()
    doc = b'{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[]}]}  '
    glb = b"glTF" + struct.pack("<II", 2, 20 + len(doc)) + struct.pack("<I", len(doc)) + b"JSON" + doc
    return {
        "truncated.ply": (ply[: len(ply) // 2], "not a readable PLY file"),
        "zero.stl": (stl[:80] + b"\0\0\0\0", "the STL holds no triangles"),
        "short.stl": (stl[:3000], "truncated: the STL header counts"),
        "nomesh.glb": (glb, "no triangle mesh"),
        "junk.glb": (b"not a glb at all" * 4, "not a readable GLB file"),
        "nan.off": (b"OFF\n3 1 0\nnan 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "NaN or infinite coordinates"),
        "points.ply": (
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
            b"property float z\nend_header\n0 0 0\n",
            "no faces",
        ),
        "empty.stl": (b"", "file is empty"),
    }


def test_broken_files_are_one_line_and_the_good_file_still_renders(tmp_path, capsys, gpu_ready, spot):
    folder = tmp_path / "in"
    folder.mkdir()
    cases = _broken_files(folder, spot)
    paths = []
    for name, (data, _) in cases.items():
        (folder / name).write_bytes(data)
        paths.append(folder / name)
    out = tmp_path / "out"
    code, _, err = run_cli(["-o", *paths, asset("dodecahedron.obj"), "--size", "24x18", "--out", out], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == len(cases), err
    for line, (name, (_, problem)) in zip(lines, cases.items()):
        assert line.startswith(f"render.py: error: {folder / name}: ") and problem in line, line
        assert not mesh_formats._PYTHON_WORDS.search(line.split(": ", 3)[-1]), line
    assert sorted(os.listdir(out)) == ["dodecahedron_none.json", "dodecahedron_none.png"]


def test_a_ply_renders_and_its_sidecar_records_the_format_and_rerenders(tmp_path, capsys, gpu_ready, spot):
    path = _export(spot, tmp_path / "spot.ply", encoding="binary", vertex_normal=True, normals=True)
    out = tmp_path / "o"
    code, _, err = run_cli(["-o", path, "--technique", "shadow-volume", "--size", "64x48", "--out", out], capsys)
    assert code == 0, err
    side = json.loads((out / "spot_shadow-volume.json").read_text())
    assert side["objects"][0]["source"]["format"] == "ply"
    again = tmp_path / "again"
    code, _, err = run_cli(["--scene", out / "spot_shadow-volume.json", "--out", again], capsys)
    assert code == 0, err
    from shadow_addon.output.files import read_png

    assert np.array_equal(
        read_png(str(out / "spot_shadow-volume.png")), read_png(str(again / "spot_shadow-volume.png"))
    )


def test_without_trimesh_obj_renders_and_other_formats_say_they_need_it(tmp_path, spot):
    """A stock Blender's Python: OBJ through the own reader, a PLY refused in one line naming trimesh."""
    ply = _export(spot, tmp_path / "spot.ply")
    args = ["-o", ply, asset("dodecahedron.obj"), "--size", "24x18", "--out", str(tmp_path / "o")]
    proc = render_without_trimesh(tmp_path, *args)
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"render.py: error: {ply}: {mesh_formats.NEEDS_TRIMESH}"
    assert sorted(os.listdir(tmp_path / "o")) == ["dodecahedron_none.json", "dodecahedron_none.png"]


def test_format_extension_and_dialog_filter():
    assert mesh_formats.format_of("a/B.PLY") == "ply" and mesh_formats.format_of("x.gltf") == "gltf"
    assert mesh_formats.format_of("x.obj") == "obj" and mesh_formats.format_of("noext") == "obj"
    assert mesh_formats.file_patterns() == "*.obj;*.ply;*.stl;*.off;*.glb;*.gltf"


def test_format_fuzz_sample_renders_or_is_refused_in_one_line(tmp_path, gpu_ready):
    """Mutated PLY/STL/OFF/GLB files, like the OBJ fuzz: render, or one line naming the file, nothing else."""
    from shadow_addon.reference import fuzz, fuzz_formats

    case_list = list(fuzz_formats.format_cases(21, 48, fuzz.base_meshes(ASSETS)))
    assert {c.suffix for c in case_list} == {".ply", ".stl", ".off", ".glb"}
    summary = fuzz.run_cases(case_list, str(tmp_path))
    assert summary["anomalies"] == []
    counts = summary["counts"]
    assert counts["crashed"] == 0 and counts["rendered"] > 5 and counts["refused"] > 5, counts


def test_unreadable_kinds_name_the_format(tmp_path):
    (tmp_path / "d.ply").mkdir()
    with pytest.raises(MeshError, match="is a directory, not a PLY file"):
        load_obj(str(tmp_path / "d.ply"))
