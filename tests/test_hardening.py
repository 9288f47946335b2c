"""Issue 14: GPU resources the GPU refuses, bad specs and sidecars, and the extremes (items 2, 3, 6).

Each case ends in an image or in one clear line (exit 2, nothing written); never a traceback.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from conftest import asset

from shadow_addon import cli
from shadow_addon.output.files import read_png

PYTHON_TEXT = ("Traceback", "Error:", "could not convert", "numpy", "invalid literal", "KeyError", "TypeError")


def run_cli(args, capsys):
    code = cli.main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    for text in PYTHON_TEXT:
        assert text not in lines[0], lines[0]
    return lines[0]


# -- item 3: GPU resources ------------------------------------------------------------------------


def test_frame_the_gpu_refuses_is_one_line_and_the_renderer_recovers(tmp_path, capsys, gpu_ready):
    out = tmp_path / "o"
    code, _, err = run_cli(["--size", "12000x12000", "--technique", "shadow-map", "--out", out], capsys)
    assert code == 2
    line = one_line(err)
    assert "12000x12000" in line and "GB of GPU memory for the G-buffer" in line and "the GPU refused it" in line
    assert not out.exists() or os.listdir(out) == []  # nothing written, no temporaries
    code, _, err = run_cli(["--size", "32x24", "--technique", "shadow-map", "--out", out], capsys)
    assert code == 0, err
    assert sorted(os.listdir(out)) == ["default_shadow-map.json", "default_shadow-map.png"]


def test_shadow_map_array_the_gpu_refuses_names_the_shadow_maps(tmp_path, capsys, gpu_ready):
    args = ["--size", "32x24", "--technique", "shadow-map", "--sm-size", "8192", "--sm-resolution", "fixed"]
    code, _, err = run_cli(args + ["--lights", "8", "--out", tmp_path], capsys)
    assert code == 2
    line = one_line(err)
    assert "8192x8192x8 layers" in line and "for the shadow maps; the GPU refused it" in line
    assert os.listdir(tmp_path) == []


def test_new_texture_limits(gpu_ready):
    import gpu

    from shadow_addon.core.gpu_util import GPUResourceError, new_texture

    limit = gpu.capabilities.max_texture_size_get()
    with pytest.raises(GPUResourceError, match=f"at most {limit}x{limit}"):
        new_texture((limit + 1, 4), "test target", format="R16F")
    layers = gpu.capabilities.max_texture_layers_get()
    with pytest.raises(GPUResourceError, match=f"at most {layers} layers"):
        new_texture((4, 4), "test array", layers=layers + 1, format="R16F")
    tex = new_texture((4, 2), "small", layers=3, format="R16F")
    assert (tex.width, tex.height) == (4, 2)
    assert issubclass(GPUResourceError, ValueError)


def test_renderer_raises_one_line_and_stays_usable(gpu_ready):
    """The add-on's engine and render operator report ``str(exc)`` of what the Renderer raises: one line."""
    from conftest import load_scene

    from shadow_addon.core.gpu_util import GPUResourceError
    from shadow_addon.render.renderer import Renderer

    scene = load_scene("dodecahedron.obj")
    with Renderer() as r:
        with pytest.raises(GPUResourceError) as info:
            r.render(scene, scene.camera.view(12000, 12000), "none")
        assert "\n" not in str(info.value)
        frame = r.render(scene, scene.camera.view(8, 6), "none")
        assert frame.color.shape == (6, 8, 4)


# -- item 2: specs and sidecars -------------------------------------------------------------------


@pytest.mark.parametrize(
    "args, problem",
    [
        (["--light", "spot:elev=abc"], "elev must be a number, got 'abc'"),
        (["--light", "spot:dist=1e308"], "dist must be within"),
        (["--light", "point:energy=nan"], "must be a finite number"),
        (["--light", "spot:color=a,b,c"], "color must be 3 comma-separated numbers"),
        (["--camera", "fov=abc"], "fov must be a number, got 'abc'"),
        (["--camera", "dist=inf"], "dist must be a finite number"),
        (["--camera", "pos=1e308,0,0:target=0,0,0"], "pos must be 3 finite"),
        (["--camera", "pos=1,2,3:target=1,2,3"], "coincide"),
    ],
)
def test_bad_specs_are_one_plain_line(tmp_path, capsys, gpu_ready, args, problem):
    code, _, err = run_cli([*args, "--size", "16x12", "--out", tmp_path], capsys)
    assert code == 2 and problem in one_line(err)
    assert os.listdir(tmp_path) == []


def _sidecar(tmp_path, capsys) -> dict:
    code, _, err = run_cli(["-o", asset("dodecahedron.obj"), "--size", "16x12", "--out", tmp_path / "src"], capsys)
    assert code == 0, err
    return json.loads((tmp_path / "src" / "dodecahedron_none.json").read_text())


def _mutations(data: dict):
    """Every field removed, and set to a string, a NaN, a wrong-shaped list and null, one at a time."""

    def walk(node, path):
        if isinstance(node, dict):
            for k in list(node):
                yield path + [k]
                yield from walk(node[k], path + [k])
        elif isinstance(node, list) and node and isinstance(node[0], (dict, list)):
            yield from walk(node[0], path + [0])

    for path in walk(data, []):
        for how in ("delete", "string", "nan", "short", "null"):
            yield path, how


def _apply(data, path, how):
    d = json.loads(json.dumps(data))
    node = d
    for k in path[:-1]:
        node = node[k]
    k = path[-1]
    if how == "delete":
        del node[k]
    else:
        node[k] = {"string": "zz", "nan": float("nan"), "short": [1, 2], "null": None}[how]
    return d


def test_every_broken_sidecar_field_is_one_line(tmp_path, capsys, gpu_ready):
    data = _sidecar(tmp_path, capsys)
    bad = tmp_path / "bad.json"
    outcomes = {"rendered": 0, "refused": 0}
    for path, how in _mutations(data):
        bad.write_text(json.dumps(_apply(data, path, how)))
        out = tmp_path / "o"
        code, _, err = run_cli(["--scene", bad, "--out", out], capsys)
        assert code in (0, 2), (path, how, err)
        if code == 2:
            line = one_line(err)
            assert str(bad) in line, (path, how, line)
            outcomes["refused"] += 1
        else:
            outcomes["rendered"] += 1  # a field the renderer does not need (timings, info, ...)
    assert outcomes["refused"] > 40 and outcomes["rendered"] > 10, outcomes
    for text, problem in [("{not json", "line 1: not a readable JSON sidecar"), ("[1, 2]", "a JSON object")]:
        bad.write_text(text)
        code, _, err = run_cli(["--scene", bad, "--out", tmp_path / "o"], capsys)
        assert code == 2 and problem in one_line(err)
    code, _, err = run_cli(["--scene", tmp_path, "--out", tmp_path / "o"], capsys)
    assert code == 2 and "is a directory" in one_line(err)


def test_skipped_faces_render_with_one_warning_line(tmp_path, capsys, gpu_ready):
    p = tmp_path / "holes.obj"
    text = open(asset("dodecahedron.obj")).read()
    n = text.count("\n") + (not text.endswith("\n"))
    p.write_text(text + ("" if text.endswith("\n") else "\n") + "f 1 2\nf 3\nl 1 2\n")
    code, out, err = run_cli(["-o", p, "--size", "16x12", "--out", tmp_path / "o"], capsys)
    assert code == 0 and err == ""
    warnings = [ln for ln in out.splitlines() if "warning" in ln]
    assert warnings == [
        f"render.py: warning: {p}: skipped 2 faces with fewer than 3 vertices (first at line {n + 1}); "
        f"1 point, line, curve or surface element (first at line {n + 3})"
    ]


# -- item 6: extremes -----------------------------------------------------------------------------


@pytest.mark.parametrize("technique", ["none", "shadow-map", "shadow-volume", "ssao+shadow-volume"])
def test_zero_lights(tmp_path, capsys, gpu_ready, technique):
    code, out, err = run_cli(["--lights", "0", "--technique", technique, "--size", "32x24", "--out", tmp_path], capsys)
    assert code == 0, err
    assert "no lights" in out
    label = technique.replace("ssao+shadow-volume", "shadow-volume+ssao")
    img = read_png(str(tmp_path / f"default_{label}.png"))
    assert img.shape == (24, 32, 4) and img[..., :3].max() > 0  # ambient light only


def test_most_lights_and_one_more(tmp_path, capsys, gpu_ready):
    from shadow_addon.core.gpu_util import MAX_LIGHTS

    args = ["--technique", "shadow-volume", "--size", "32x24", "--out", tmp_path, "--passes"]
    code, _, err = run_cli(["--lights", MAX_LIGHTS, *args], capsys)
    assert code == 0, err
    assert np.load(tmp_path / "default_shadow-volume.npz")["visibility"].shape == (MAX_LIGHTS, 24, 32)
    code, _, err = run_cli(["--lights", MAX_LIGHTS + 1, *args[:-1]], capsys)
    assert code == 2 and f"at most {MAX_LIGHTS} lights" in one_line(err)
    code, _, err = run_cli(["--lights", MAX_LIGHTS, "--technique", "shadow-map", "--sm-size", "512", *args[2:]], capsys)
    assert code == 0, err


@pytest.mark.parametrize("technique", ["shadow-map", "shadow-volume"])
def test_light_inside_the_mesh_shadows_everything_outside(tmp_path, capsys, gpu_ready, technique):
    args = ["--light", "point:elev=30:azim=10:dist=0.05", "--technique", technique, "--passes"]
    code, _, err = run_cli([*args, "--size", "64x48", "--out", tmp_path], capsys)
    assert code == 0, err
    npz = np.load(tmp_path / f"default_{technique}.npz")
    hit = np.all(np.isfinite(npz["position"]), axis=-1)
    floor = hit & (np.abs(npz["position"][..., 2]) < 1e-3)
    assert floor.sum() > 100
    assert npz["visibility"][0][floor].mean() < 0.02  # the closed dodecahedron hides the light


@pytest.mark.parametrize("technique", ["shadow-map", "shadow-volume"])
def test_light_on_the_floor_plane(tmp_path, capsys, gpu_ready, technique):
    args = ["--light", "point:elev=0:azim=40:dist=2", "--light", "sun:elev=0", "--technique", technique]
    code, _, err = run_cli([*args, "--size", "32x24", "--out", tmp_path], capsys)
    assert code == 0, err
    assert read_png(str(tmp_path / f"default_{technique}.png")).shape == (24, 32, 4)


@pytest.mark.parametrize("technique", ["none", "shadow-map", "shadow-volume", "ssao"])
def test_camera_inside_the_mesh(tmp_path, capsys, gpu_ready, technique):
    side = _sidecar(tmp_path, capsys)
    c = side["frame"]["center"]
    cam = f"pos={c[0]},{c[1]},{c[2]}:target={c[0] + 1},{c[1]},{c[2]}"
    code, _, err = run_cli(["--camera", cam, "--technique", technique, "--size", "32x24", "--out", tmp_path], capsys)
    assert code == 0, err
    assert read_png(str(tmp_path / f"default_{technique}.png")).shape == (24, 32, 4)


@pytest.mark.parametrize("technique", ["none", "shadow-map", "shadow-volume", "ssao+shadow-map"])
def test_one_pixel_image(tmp_path, capsys, gpu_ready, technique):
    code, _, err = run_cli(["--size", "1x1", "--technique", technique, "--out", tmp_path], capsys)
    assert code == 0, err
    label = technique.replace("ssao+shadow-map", "shadow-map+ssao")
    assert read_png(str(tmp_path / f"default_{label}.png")).shape == (1, 1, 4)


def test_largest_image_sizes(tmp_path, capsys, gpu_ready):
    import gpu

    limit = gpu.capabilities.max_texture_size_get()
    code, _, err = run_cli(["--size", f"{limit}x2", "--out", tmp_path / "wide"], capsys)
    assert code == 0, err
    assert read_png(str(tmp_path / "wide" / "default_none.png")).shape == (2, limit, 4)
    code, _, err = run_cli(["--size", f"{limit + 1}x2", "--out", tmp_path / "over"], capsys)
    assert code == 2 and f"outside 1..{limit}" in one_line(err)
    code, _, err = run_cli(["--size", f"{limit}x{limit}", "--out", tmp_path / "max"], capsys)
    if code == 2:  # llvmpipe: 2 GiB textures are refused, and the G-buffer needs more
        line = one_line(err)
        assert f"{limit}x{limit}" in line and "GB of GPU memory" in line and "the GPU refused it" in line
        assert not (tmp_path / "max").exists() or os.listdir(tmp_path / "max") == []
    else:
        assert code == 0, err
        assert read_png(str(tmp_path / "max" / "default_none.png")).shape == (limit, limit, 4)


@pytest.mark.slow
def test_five_million_triangles(gpu_ready):
    """A 5-million-triangle mesh renders through the G-buffer and shadow maps (or names its limit).

    Shadow volumes at this size cost about a minute of adjacency and extrusion on llvmpipe (left to the benches)."""
    from shadow_addon.core.gpu_util import GPUResourceError
    from shadow_addon.core.scene import scene_from_mesh
    from shadow_addon.core.synthetic import sphere_for
    from shadow_addon.render.renderer import Renderer

    mesh = sphere_for(5_000_000)
    assert len(mesh.triangles) >= 5_000_000
    scene = scene_from_mesh(mesh, np.eye(4), n_lights=1)
    with Renderer() as r:
        for technique in ("none", "shadow-map"):
            try:
                frame = r.render(scene, scene.camera.view(32, 24), technique, passes=True)
            except GPUResourceError as exc:  # the limit, named in one line
                assert "\n" not in str(exc) and "GPU" in str(exc)
                continue
            assert np.isfinite(frame.passes["position"]).any()
