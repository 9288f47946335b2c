"""scripts/render.py: outputs, sidecar, reproducibility, placement flags and bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT, asset

from shadow_addon import cli
from shadow_addon.output.files import read_png


def run_cli(args, capsys):
    code = cli.main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.lts
def test_script_renders_default_scene_in_a_fresh_process(tmp_path):
    """The README's render command path: a new interpreter running scripts/render.py."""
    proc = subprocess.run(
        [sys.executable, os.path.join(ROOT, "scripts", "render.py"), "--out", str(tmp_path), "--size", "160x120"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == ""  # EGL probing noise is held back
    img = read_png(str(tmp_path / "default_none.png"))
    assert img.shape == (120, 160, 4)
    assert sorted(os.listdir(tmp_path)) == ["default_none.json", "default_none.png"]


def test_outputs_sizes_and_sidecar(tmp_path, capsys, gpu_ready):
    code, _, err = run_cli(["-o", asset("suzanne.obj"), "--size", "200x150", "--out", tmp_path, "--passes"], capsys)
    assert code == 0, err
    img = read_png(str(tmp_path / "suzanne_none.png"))
    assert img.shape == (150, 200, 4)
    side = json.loads((tmp_path / "suzanne_none.json").read_text())
    assert side["width"] == 200 and side["height"] == 150
    assert side["technique"] == "none" and side["image"] == "suzanne_none.png"
    assert len(side["lights"]) == 3
    for light in side["lights"]:
        assert set(light) >= {"type", "position", "direction", "color", "energy", "spot_angle"}
        assert np.linalg.norm(light["direction"]) == pytest.approx(1.0)
    mesh_obj, floor = side["objects"]
    assert mesh_obj["source"]["type"] == "obj" and mesh_obj["source"]["path"] == os.path.abspath(asset("suzanne.obj"))
    assert floor["source"] == {"type": "floor", "size": 10.0}
    assert mesh_obj["report"]["nonmanifold_edges"] == 1
    assert {"gbuffer", "composite", "total"} <= set(side["timings_ms"])
    npz = np.load(tmp_path / "suzanne_none.npz")
    assert npz["position"].shape == (150, 200, 3) and npz["position"].dtype == np.float32
    # the image's lit pixels are where the position pass has a surface, row 0 at the top
    bg = np.all(np.isnan(npz["position"]), axis=-1)
    expected_bg = np.round(np.array(side["background"]) ** (1 / 2.4) * 255)  # rough sRGB
    assert bg[0].all() and np.abs(img[0, :, :3].astype(float).mean(axis=0) - expected_bg).max() < 25


def test_sidecar_matrices_reproject_positions_to_their_pixels(tmp_path, capsys, gpu_ready):
    code, _, err = run_cli(["-o", asset("teapot.obj"), "--size", "160x120", "--out", tmp_path, "--passes"], capsys)
    assert code == 0, err
    side = json.loads((tmp_path / "teapot_none.json").read_text())
    pos = np.load(tmp_path / "teapot_none.npz")["position"].astype(np.float64)
    vp = np.array(side["camera"]["view_to_clip"]) @ np.array(side["camera"]["world_to_view"])
    hit = np.all(np.isfinite(pos), axis=-1)
    rows, cols = np.nonzero(hit)
    clip = np.concatenate([pos[hit], np.ones((hit.sum(), 1))], axis=1) @ vp.T
    ndc = clip[:, :2] / clip[:, 3:4]
    x = (ndc[:, 0] + 1) / 2 * side["width"]
    y = (1 - ndc[:, 1]) / 2 * side["height"]
    assert np.abs(x - (cols + 0.5)).max() < 0.02 and np.abs(y - (rows + 0.5)).max() < 0.02
    # and the object matrix maps the raw file coordinates into that world
    from shadow_addon.core.mesh import load_obj

    mesh, _ = load_obj(asset("teapot.obj"))
    m = np.array(side["objects"][0]["matrix"])
    world = mesh.positions @ m[:3, :3].T + m[:3, 3]
    assert world[:, 2].min() == pytest.approx(0.0, abs=1e-9)  # resting on the floor


def test_scene_sidecar_reproduces_the_image(tmp_path, capsys, gpu_ready):
    a, b = tmp_path / "a", tmp_path / "b"
    code, _, err = run_cli(
        [
            "-o",
            asset("spot.obj"),
            "--size",
            "160x120",
            "--out",
            a,
            "--light",
            "spot:elev=40:azim=10:color=1,0.5,0.2",
            "--camera",
            "elev=15:azim=-100:fov=50",
        ],
        capsys,
    )
    assert code == 0, err
    code, _, err = run_cli(["--scene", a / "spot_none.json", "--out", b], capsys)
    assert code == 0, err
    np.testing.assert_array_equal(read_png(str(a / "spot_none.png")), read_png(str(b / "spot_none.png")))
    sa, sb = (json.loads((d / "spot_none.json").read_text()) for d in (a, b))
    assert sa["camera"] == sb["camera"] and sa["lights"] == sb["lights"]


def test_scene_refuses_a_mesh_that_changed_since_the_sidecar(tmp_path, capsys, gpu_ready):
    """Issue 26 item 6: the sidecar keeps the OBJ's size, SHA-256 and reader version; --scene checks them."""
    import hashlib

    mesh = tmp_path / "tri.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n")
    a = tmp_path / "a"
    code, _, err = run_cli(["-o", mesh, "--size", "32x24", "--quiet", "--out", a], capsys)
    assert code == 0, err
    side = a / "tri_none.json"
    src = json.loads(side.read_text())["objects"][0]["source"]
    data = mesh.read_bytes()
    assert (src["bytes"], src["sha256"]) == (len(data), hashlib.sha256(data).hexdigest())
    assert src["reader"] == __import__("shadow_addon.core.mesh").core.mesh.READER_VERSION

    mesh.write_text("v 0 0 0\nv 2 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n")  # same size, other content
    b = tmp_path / "b"
    code, out, err = run_cli(["--scene", side, "--out", b], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert str(side) in err and str(mesh) in err and "changed" in err and "--allow-changed-mesh" in err
    assert not b.exists() or os.listdir(b) == []

    code, out, err = run_cli(["--scene", side, "--allow-changed-mesh", "--out", b], capsys)
    assert code == 0, err
    assert "warning" in out and "changed since" in out
    new = json.loads((b / "tri_none.json").read_text())["objects"][0]["source"]
    assert new["sha256"] == hashlib.sha256(mesh.read_bytes()).hexdigest()  # the mesh it rendered, not the old one

    old = json.loads((b / "tri_none.json").read_text())
    old["objects"][0]["source"]["reader"] = 0  # a sidecar of an older reader: same bytes, a warning only
    side.write_text(json.dumps(old))
    code, out, err = run_cli(["--scene", side, "--out", tmp_path / "c"], capsys)
    assert code == 0, err
    assert "reader version 0" in out


def test_light_and_camera_placement_in_the_scene_frame(tmp_path, capsys, gpu_ready):
    code, _, err = run_cli(
        [
            "--size",
            "64x48",
            "--out",
            tmp_path,
            "--light",
            "sun:elev=30:azim=90",
            "--light",
            "point:elev=60:azim=0:dist=3:energy=5",
            "--camera",
            "elev=10:azim=180:dist=5",
        ],
        capsys,
    )
    assert code == 0, err
    side = json.loads((tmp_path / "default_none.json").read_text())
    sun, point = side["lights"]
    e = np.radians(30)
    np.testing.assert_allclose(sun["direction"], [0, -np.cos(e), -np.sin(e)], atol=1e-9)
    center = np.array(side["frame"]["center"])
    np.testing.assert_allclose(np.linalg.norm(np.array(point["position"]) - center), 3.0)
    assert point["energy"] == 5.0
    cam = np.array(side["camera"]["position"]) - center
    np.testing.assert_allclose(cam, 5 * np.array([-np.cos(np.radians(10)), 0, np.sin(np.radians(10))]), atol=1e-9)


@pytest.mark.parametrize(
    "name, content, problem",
    [
        ("missing.obj", None, "no such file"),
        ("empty.obj", b"", "empty"),
        ("binary.obj", bytes(range(256)) * 8, "binary"),
        ("nofaces.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
        ("nan.obj", b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "NaN"),
        ("range.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "line 4: face refers to vertex 4, but the file has 3"),
    ],
)
def test_bad_input_one_line_exit_2_no_output(tmp_path, capsys, gpu_ready, name, content, problem):
    src = tmp_path / "in" / name
    src.parent.mkdir()
    if content is not None:
        src.write_bytes(content)
    out = tmp_path / "out"
    code, _, err = run_cli(["-o", src, asset("dodecahedron.obj"), "--out", out, "--size", "64x48"], capsys)
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and str(src) in lines[0] and problem in lines[0], err
    # the good file of the same call still rendered; nothing of the bad one, no temporaries
    assert sorted(os.listdir(out)) == ["dodecahedron_none.json", "dodecahedron_none.png"]


def test_directory_input(tmp_path, capsys, gpu_ready):
    code, _, err = run_cli(["-o", tmp_path, "--out", tmp_path / "o"], capsys)
    assert code == 2 and "is a directory" in err and str(tmp_path) in err
    assert not (tmp_path / "o").exists() or os.listdir(tmp_path / "o") == []


def test_glob_renders_several_files_in_one_process(tmp_path, capsys, gpu_ready):
    for name in ("dodecahedron.obj", "suzanne.obj"):
        (tmp_path / name).write_bytes(open(asset(name), "rb").read())
    code, _, err = run_cli(["-o", str(tmp_path / "*.obj"), "--out", tmp_path / "o", "--size", "32x24"], capsys)
    assert code == 0, err
    assert sorted(p for p in os.listdir(tmp_path / "o") if p.endswith(".png")) == [
        "dodecahedron_none.png",
        "suzanne_none.png",
    ]


@pytest.mark.parametrize(
    "args, problem",
    [
        (["--light", "laser:elev=3"], "type must be one of"),
        (["--light", "spot:angle=0"], "spot angle"),
        (["--light", "spot:colour=1,1,1"], "unknown key"),
        (["--light", "point:dist=0"], "dist must be > 0"),
        (["--camera", "fov=0"], "fov"),
        (["--technique", "raytrace"], "unknown technique"),
    ],
)
def test_bad_flags(tmp_path, capsys, gpu_ready, args, problem):
    code, _, err = run_cli([*args, "--out", tmp_path, "--size", "32x24"], capsys)
    assert code == 2 and problem in err and len(err.strip().splitlines()) == 1, err
    assert not any(p.endswith(".png") for p in os.listdir(tmp_path))


def test_bad_size_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["--size", "big"])
    assert info.value.code == 2 and "640x480" in capsys.readouterr().err


def test_sv_debug_writes_the_volumes_picture(tmp_path, capsys, gpu_ready):
    code, _, err = run_cli(
        ["--technique", "shadow-volume", "--sv-debug", "--size", "96x72", "--out", tmp_path, "--passes"], capsys
    )
    assert code == 0, err
    side = json.loads((tmp_path / "default_shadow-volume.json").read_text())
    assert side["extra_images"] == {"volumes": "default_shadow-volume_volumes.png"}
    volumes = read_png(str(tmp_path / "default_shadow-volume_volumes.png"))
    assert volumes.shape == (72, 96, 4) and volumes[..., :3].max() > 50
    counts = np.load(tmp_path / "default_shadow-volume.npz")["sv_count"]
    assert counts.shape == (3, 72, 96) and (np.abs(counts) > 0.5).any()


@pytest.mark.lts
@pytest.mark.parametrize("technique", ["shadow-map", "shadow-volume", "ssao", "ssao+shadow-map"])
def test_technique_passes_in_the_npz_and_settings_in_the_sidecar(tmp_path, capsys, gpu_ready, technique):
    code, _, err = run_cli(["--technique", technique, "--size", "96x72", "--out", tmp_path, "--passes"], capsys)
    assert code == 0, err
    label = technique if technique != "ssao+shadow-map" else "shadow-map+ssao"
    side = json.loads((tmp_path / f"default_{label}.json").read_text())
    npz = np.load(tmp_path / f"default_{label}.npz")
    for name in label.split("+"):
        assert side["settings"][name]  # every setting of each technique, defaults included
    if "shadow" in label:
        vis = npz["visibility"]
        assert vis.shape == (3, 72, 96) and 0.0 <= vis.min() and vis.max() <= 1.0 and (vis < 0.5).any()
    if "ssao" in label:
        ao = npz["ao"]
        assert ao.shape == (72, 96) and np.nanmin(ao) < 0.9 and "ao_raw" in npz


def test_sidecar_without_fields_is_one_line(tmp_path, capsys, gpu_ready):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"objects": [], "lights": [], "camera": {}}))
    code, _, err = run_cli(["--scene", bad, "--out", tmp_path / "o"], capsys)
    assert code == 2 and str(bad) in err and len(err.strip().splitlines()) == 1, err
    bad.write_text("{not json")
    code, _, err = run_cli(["--scene", bad, "--out", tmp_path / "o"], capsys)
    assert code == 2 and "not a readable JSON sidecar" in err


def test_unwritable_output_is_one_line(tmp_path, capsys, gpu_ready):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code, _, err = run_cli(["--size", "32x24", "--out", blocker / "sub"], capsys)
    assert code == 2 and "cannot write" in err and len(err.strip().splitlines()) == 1, err


def test_outputs_have_a_normal_file_mode(tmp_path, capsys, gpu_ready):
    code, _, _ = run_cli(["--size", "32x24", "--out", tmp_path, "--passes"], capsys)
    assert code == 0
    umask = os.umask(0)
    os.umask(umask)
    for name in os.listdir(tmp_path):
        assert (os.stat(tmp_path / name).st_mode & 0o777) == (0o666 & ~umask), name
