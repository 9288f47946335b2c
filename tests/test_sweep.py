"""Sweeps (issue 17): spec expansion, a 2-worker LocalCluster run, error rows, resumption, the report."""

from __future__ import annotations

import json
import os
import shutil
import signal
import textwrap
import xml.dom.minidom

import numpy as np
import pytest
from conftest import asset

from shadow_addon.sweep import spec as sweep_spec


def write_spec(folder, text: str) -> str:
    path = os.path.join(folder, "sweep.yaml")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    return path


def documented_example() -> str:
    """The sweep file that :mod:`shadow_addon.sweep.spec`'s docstring shows (the block after its ``::``)."""
    block = sweep_spec.__doc__.split("::\n\n", 1)[1].split("\n\n", 1)[0]
    return textwrap.dedent(block)


def test_relative_paths_globs_dedupe_and_grid(tmp_path):
    """The documented example, its meshes in a folder of the test's: paths, globs, dedupe, the grid."""
    assets = tmp_path / "assets"
    assets.mkdir()
    for name in ("dodecahedron.obj", "spot.obj"):
        shutil.copy(asset(name), assets / name)
    text = documented_example()
    assert '[../shared/assets/spot.obj, "../shared/assets/*.obj"]' in text
    path = write_spec(tmp_path, text.replace("../shared/assets/", "assets/"))
    s = sweep_spec.load(path)
    assert s.out == str(tmp_path / "sweeps" / "demo")  # relative to the sweep file's folder
    assert s.meshes == [str(assets / "spot.obj"), str(assets / "dodecahedron.obj")]  # matched twice: once
    items = sweep_spec.plan(s)
    # per mesh and rig: shadow-map 4 settings + shadow-volume 2 + ssao+shadow-map 4 (ssao has no grid)
    assert len(items) == 2 * 2 * (4 + 2 + 4)
    assert len({it["item"] for it in items}) == len(items)
    assert {it["settings_label"] for it in items if it["technique"] == "shadow-volume"} == {
        "shadow-volume.casters=both",
        "shadow-volume.casters=auto",
    }
    again = [it["item"] for it in sweep_spec.plan(sweep_spec.load(path))]
    assert again == [it["item"] for it in items]  # keys are stable
    with open(assets / "spot.obj", "a", encoding="utf-8") as fh:
        fh.write("\n# edited\n")
    changed = {it["item"] for it in sweep_spec.plan(sweep_spec.load(path))}
    assert len(changed & {it["item"] for it in items}) == len(items) // 2  # a changed mesh is new work


@pytest.mark.parametrize(
    "body, message",
    [
        ("out: x\nmeshes: [a.obj]\ntechnique: [shadow-map]\n", "unknown key(s) technique"),
        ("out: x\nmeshes: [a.obj]\ntechniques: [shadow-mop]\n", "unknown technique 'shadow-mop'"),
        ("out: x\nmeshes: [a.obj]\nsettings: {shadow-map: {sise: [1]}}\n", "unknown setting(s) sise"),
        ("out: x\nmeshes: [a.obj]\nsizes: [64by48]\n", "size must look like"),
        ("meshes: [a.obj]\n", "'out' (the output folder) is missing"),
        ("out: x\nmeshes: [nothing/*.obj]\n", "no meshes"),
        ("out: x\nmeshes: [a.obj\n", "not valid YAML"),
    ],
)
def test_bad_spec_is_one_line_and_exit_2(tmp_path, capsys, body, message):
    from shadow_addon.sweep.cli import main

    path = write_spec(tmp_path, body)
    assert main([path, "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("sweep.py: error: ") and message in err and "\n" not in err


def test_render_process_renders_writes_and_exits_cleanly(tmp_path, monkeypatch):
    """One item through a worker's render process, without Dask; the process frees its GPU objects and exits 0."""
    from shadow_addon.sweep import worker

    s = sweep_spec.from_dict(
        {
            "out": str(tmp_path),
            "meshes": [asset("dodecahedron.obj")],
            "techniques": ["shadow-volume"],
            "sizes": ["32x24"],
        }
    )
    (item,) = sweep_spec.plan(s)
    row = worker.run_item(item)
    assert row["error"] is None and row["frame_ms"] > 0 and row["worker"].startswith("local-")
    assert os.path.exists(os.path.join(item["dir"], "row.json"))
    assert os.path.exists(os.path.join(s.out, row["image"]))
    again = worker.run_item(item)
    assert again["render_pid"] == row["render_pid"]  # one process (renderer, caches) for every item
    assert again["mesh_loaded"] is False and row["mesh_loaded"] is True

    # a render process that dies while rendering: that item is an error row, the next one gets a new process
    dying = worker._process()
    os.kill(dying.pid, signal.SIGKILL)
    dying.proc.wait()
    monkeypatch.setattr(worker, "_process", lambda: dying)
    lost = worker.run_item(item)
    assert lost["error"] == "the render process died (signal 9)"
    monkeypatch.undo()
    fresh = worker.run_item(item)
    assert fresh["error"] is None and fresh["render_pid"] not in (row["render_pid"], None)
    assert worker.stop() == 0


@pytest.mark.slow
def test_two_worker_sweep_outputs_rows_errors_resumption_report(tmp_path):
    from shadow_addon.sweep import report, runner, table

    bad = tmp_path / "broken.obj"
    bad.write_text("this is not an OBJ file\n")
    path = write_spec(
        tmp_path,
        f"""
out: out
meshes: [{asset("dodecahedron.obj")}, {asset("suzanne.obj")}, broken.obj]
techniques: [shadow-map, ssao+shadow-volume]
sizes: [64x48]
lights: ["sun:elev=50 spot:elev=60:azim=120"]
settings:
  shadow-map: {{size: [512, 1024]}}
  ssao: {{samples: [8, 16]}}
fidelity: true
frames: 1
warmup: 0
ao_rays: 8
ao_pixels: 400
""",
    )
    s = sweep_spec.load(path)
    first = runner.run(s, workers=2, progress=False, log=lambda *a: None)
    assert first["workers"] == 2 and first["errors_total"] == 4 and len(first["error_items"]) == 4
    assert first["items"] == 12 and first["rendered"] == 12 and first["skipped"] == 0
    assert first["errors"] == 4  # the broken mesh, once per technique and setting

    rows = table.read(s.out)
    assert len(rows) == 12 and "error" in rows[0]
    good = [r for r in rows if not r["error"]]
    assert len(good) == 8
    assert {(r["mesh_name"], r["technique"]) for r in good} == {
        (m, t) for m in ("dodecahedron", "suzanne") for t in ("shadow-map", "shadow-volume+ssao")
    }
    assert {r["settings_label"] for r in good if r["technique"] == "shadow-map"} == {
        "shadow-map.size=512",
        "shadow-map.size=1024",
    }
    for r in good:
        assert r["frame_ms"] > 0 and r["worker"] and r["lights"] == 2
        assert 0.0 <= r["mismatch"] <= 0.2 and 0.0 <= r["interior_mismatch"] <= r["mismatch"] + 1e-9
        image = os.path.join(s.out, r["image"])
        assert os.path.getsize(image) > 0
        with open(image[: -len(".png")] + ".json", encoding="utf-8") as fh:
            side = json.load(fh)
        assert side["sweep_item"] == r["item"] and side["width"] == 64 and side["height"] == 48
        assert side["settings"]["shadow-map" if r["technique"] == "shadow-map" else "ssao"]
        if "ssao" in r["technique"]:
            assert 0.0 <= r["ao_mae"] < 0.5 and r["ao_pixels"] > 0
    by_setting = {r["settings_label"]: r for r in good if r["mesh_name"] == "suzanne"}
    assert side["settings"] and by_setting["ssao.samples=8"]["item"] != by_setting["ssao.samples=16"]["item"]
    loads = {}
    for r in good:  # each render process loads each mesh once, whatever number of items it renders
        loads.setdefault((r["render_pid"], r["mesh_name"]), []).append(r["mesh_loaded"])
    assert all(flags.count(True) == 1 for flags in loads.values()) and len(loads) < len(good)
    assert len({r["worker"] for r in rows}) == 2  # both workers rendered
    errors = [r for r in rows if r["error"]]
    assert {r["mesh_name"] for r in errors} == {"broken"} and {r["error_kind"] for r in errors} == {"input"}
    import pyarrow.parquet as pq

    typed = pq.read_table(os.path.join(s.out, "results.parquet"))
    assert typed.num_rows == 12 and str(typed.schema.field("width").type) == "int64"
    assert (
        str(typed.schema.field("mismatch").type) == "double" and str(typed.schema.field("mesh_loaded").type) == "bool"
    )
    assert all("broken.obj" in r["error"] and "\n" not in r["error"] for r in errors)
    # no item writes half files: only finished names in the item folders
    leftovers = [f for _, _, fs in os.walk(s.out) for f in fs if f.endswith(".tmp") or ".tmp." in f]
    assert leftovers == []

    # started again: everything is done, nothing renders, no output is rewritten
    stamps = {r["item"]: os.stat(os.path.join(s.out, r["image"])).st_mtime_ns for r in good}
    second = runner.run(s, workers=2, progress=False, log=lambda *a: None)
    assert second["rendered"] == 0 and second["skipped"] == 12 and second["workers"] == 0
    assert {r["item"]: os.stat(os.path.join(s.out, r["image"])).st_mtime_ns for r in good} == stamps
    assert len(table.read(s.out)) == 12

    # a sweep killed before two items finished: only those two render again, here on an existing
    # cluster (what --scheduler ADDRESS does)
    lost = [good[0], good[5]]
    for r in lost:
        os.unlink(os.path.join(s.out, "items", r["item"], "row.json"))
    cluster = runner.local_cluster(2)
    try:
        third = runner.run(s, scheduler=cluster.scheduler_address, progress=False, log=lambda *a: None)
    finally:
        cluster.close()
    assert third["rendered"] == 2 and third["skipped"] == 10 and third["errors"] == 0 and third["workers"] == 2
    assert sorted(r["item"] for r in table.read(s.out) if not r["error"]) == sorted(r["item"] for r in good)

    page = report.write(s.out)
    text = open(page, encoding="utf-8").read()
    for name in ("mismatch", "interior_mismatch", "ao_mae"):
        assert f"plots/{name}.png" in text and f"plots/{name}.svg" in text
        svg = xml.dom.minidom.parse(os.path.join(s.out, "plots", f"{name}.svg"))
        assert svg.getElementsByTagName("path")
        assert open(os.path.join(s.out, "plots", f"{name}.png"), "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    assert "Averages cover unequal item sets" not in text  # the broken mesh fails every setting alike
    assert "| shadow-map | shadow-map.size=512 | 2 |" in text
    assert "## Errors (4)" in text


def test_shipped_demo_sweep_expands():
    """sweeps/demo.yaml (the issue's form): its meshes are found from its own folder, spot.obj once."""
    from conftest import ROOT

    s = sweep_spec.load(os.path.join(ROOT, "sweeps", "demo.yaml"))
    assert s.out == os.path.join(ROOT, "sweeps", "demo")
    names = [os.path.basename(m) for m in s.meshes]
    assert names[0] == "spot.obj" and names.count("spot.obj") == 1
    assert len(names) == len([f for f in os.listdir(os.path.join(ROOT, "assets")) if f.endswith(".obj")])
    assert s.fidelity and s.lights == ["default", "sun:elev=30 point:elev=60:dist=3"]
    assert len(sweep_spec.plan(s)) == len(names) * 2 * (4 + 2 + 4)


def test_rigs_and_cameras_build_like_render_py():
    from shadow_addon.core.mesh import load_obj
    from shadow_addon.sweep.render_server import build_scene

    mesh, axes = load_obj(asset("dodecahedron.obj"))
    default = build_scene(mesh, axes, "default", "default")
    assert [light.type for light in default.lights] == ["spot"] * 3
    assert len(build_scene(mesh, axes, "default:2", "default").lights) == 2
    custom = build_scene(mesh, axes, "sun:elev=30 point:elev=60:dist=3", "elev=20:azim=-40:fov=35")
    assert [light.type for light in custom.lights] == ["sun", "point"]
    assert not np.allclose(custom.camera.view_matrix, default.camera.view_matrix)
    with pytest.raises(ValueError, match="unknown key"):
        build_scene(mesh, axes, "sun:elevation=30", "default")
    with pytest.raises(ValueError, match="default:N needs a number"):
        build_scene(mesh, axes, "default:many", "default")


@pytest.mark.slow
def test_error_rows_exit_1_and_infrastructure_errors_are_retried(tmp_path, capsys):
    """Issue 25: a sweep with error rows exits 1 naming them; an infrastructure error row (a dead worker) renders
    again on the next run by itself, an input error (a broken mesh) stays."""
    from shadow_addon.sweep import table
    from shadow_addon.sweep.cli import main

    (tmp_path / "broken.obj").write_text("not an OBJ\n")
    path = write_spec(
        tmp_path,
        f"out: out\nmeshes: [{asset('dodecahedron.obj')}, broken.obj]\ntechniques: [none]\nsizes: [32x24]\n"
        "frames: 1\nwarmup: 0\n",
    )
    assert main([path, "--workers", "1", "--no-progress", "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sweep.py: 1 of 2 items hold an error: ") and "broken" in err[0]
    rows = {r["mesh_name"]: r for r in table.read(str(tmp_path / "out"))}
    good = rows["dodecahedron"]
    row_path = tmp_path / "out" / "items" / good["item"] / "row.json"
    data = json.loads(row_path.read_text())
    data.update(error="KilledWorker: the worker died", error_kind="infrastructure")
    row_path.write_text(json.dumps(data))
    assert main([path, "--workers", "1", "--no-progress"]) == 1
    out = capsys.readouterr().out
    assert "1 done already, 1 to render (1 of them again after an error)" in out
    rows = {r["mesh_name"]: r for r in table.read(str(tmp_path / "out"))}
    assert rows["dodecahedron"]["error"] is None and rows["broken"]["error_kind"] == "input"


@pytest.mark.slow
def test_ctrl_c_stops_the_coordinator_only_writes_the_table_and_exits_130(tmp_path):
    """Ctrl-C as a terminal sends it (SIGINT to the whole foreground process group): one line, exit 130, no
    traceback from any worker or render process, the table written; the next run renders only what is missing."""
    import subprocess
    import sys
    import time

    from conftest import ROOT

    meshes = ", ".join(asset(n) for n in ("dodecahedron.obj", "suzanne.obj", "spot.obj", "teapot.obj"))
    path = write_spec(
        tmp_path,
        f"out: out\nmeshes: [{meshes}]\ntechniques: [shadow-volume, shadow-map, ssao]\nsizes: [64x48]\n"
        "frames: 2\nwarmup: 1\n",
    )
    cmd = [sys.executable, os.path.join(ROOT, "scripts", "sweep.py"), path, "--workers", "1", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    items = tmp_path / "out" / "items"
    deadline = time.time() + 240
    while time.time() < deadline and not any(items.glob("*/row.json")):
        time.sleep(0.2)
    assert any(items.glob("*/row.json")), "no item finished"
    os.killpg(proc.pid, signal.SIGINT)  # the whole process group, as the terminal does
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-3000:]
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err[-3000:]
    assert lines[-1].startswith("sweep.py: interrupted: ") and "run again" in lines[-1]
    assert (tmp_path / "out" / "results.csv").exists()
    done = len(list(items.glob("*/row.json")))
    assert 1 <= done < 12
    rerun = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr[-3000:]
    assert f"{done} done already, {12 - done} to render" in rerun.stdout
