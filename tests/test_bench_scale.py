"""scripts/bench.py --scale (issue 23's bench): a real quick run's fields, and targets worked out from its numbers."""

from __future__ import annotations

import copy
import json
import os
import statistics
import subprocess
import sys

import pytest
from conftest import ROOT

from shadow_addon.reference.bench import report, scale, scale_child


def _section(wb_ms: float, ee_ms: float, ours_ms: float, moved_ms: float, mismatch: float) -> dict:
    """A scale section as the children write it, with every scene of the full plan and the given figures."""
    plan = scale.ScalePlan(False)
    scenes = []
    for spec in plan.scenes():
        s = dict(spec, objects=max(1, spec["count"]), triangles=1000 * spec["count"], build_s=1.0)
        if spec["kind"] == "field":
            s["shadow"] = {"mismatch": mismatch, "interior_mismatch": 0.0, "pixels": 1000}
        else:
            ms = {"workbench": wb_ms, "eevee": ee_ms} | {t: ours_ms for t in scale.TECHNIQUES}
            s["configs"] = {k: {"median_ms": v, "n": 3, "cold_ms": v, "times_s": [v / 1000] * 3} for k, v in ms.items()}
            s["moved"] = (
                {t: {"median_ms": moved_ms, "ratio_to_warm": moved_ms / ours_ms} for t in scale.TECHNIQUES}
                if spec.get("move")
                else {}
            )
        scenes.append(s)
    return {
        "quick": False,
        "width": 640,
        "height": 360,
        "frames": 3,
        "slow_s": 20.0,
        "target_objects": plan.target_objects,
        "target_instances": plan.instances,
        "target_triangles": plan.target_big,
        "techniques": list(scale.TECHNIQUES),
        "machine": {"processor": "x86_64", "cpus": 2, "gpu_renderer": "llvmpipe", "blender_version": "5.0"},
        "date": "2026-12-20 09:00:00 UTC",
        "duration_s": 3000.0,
        "scenes": scenes,
    }


def test_the_orbit_benchs_figures_fill_the_viewport_target(tmp_path):
    """scale.attach_orbit: bench/orbit.json's camera-only ratio is the viewport target's figure (met or not by its
    limit, its rounds the range) and the page shows the orbit's table; a missing or unreadable file changes nothing."""
    section = _section(wb_ms=3100, ee_ms=10100, ours_ms=1000, moved_ms=1290, mismatch=0.0019)
    section["targets"] = scale.scale_targets(section)
    assert scale.attach_orbit(section, str(tmp_path / "none.json")) is section
    (tmp_path / "bad.json").write_text("{not json")
    assert scale.attach_orbit(section, str(tmp_path / "bad.json")) is section

    def saved(camera_only):
        ratios = {
            "overlay": {"label": "overlay / Solid", "measured": 1.2, "rounds": [1.1, 1.3], "limit": 1.15,
                        "higher_is_better": False},
            "camera_only": {"label": "camera-only", "measured": camera_only, "rounds": [1.0, 1.25], "limit": 1.2,
                            "higher_is_better": False},
        }  # fmt: skip
        path = tmp_path / "orbit.json"
        path.write_text(json.dumps({"date": "2026-12-25 03:00:00 UTC", "window": "1024x640", "ratios": ratios}))
        return scale.attach_orbit(section, str(path))

    for value, met in ((1.1, True), (1.3, False)):
        sec = saved(value)
        viewport = [c for c in sec["targets"] if "viewport" in c["target"]]
        assert len(viewport) == 1 and viewport[0]["measured"] == value and viewport[0]["met"] is met
        assert viewport[0]["range"] == [1.0, 1.25] and viewport[0]["noise_decides"]
        assert "2026-12-25 03:00:00 UTC" in viewport[0]["target"]
        page = "\n".join(report.scale_markdown(sec))
        assert "The real window's orbit" in page
        assert "| overlay / Solid | 1.20 | 1.10, 1.30 | <= 1.15 | **no** |" in page


def test_targets_follow_the_numbers():
    """Met or not is the ratio against the limit: one scene's figures moved across a limit flip its lines only."""
    met = _section(wb_ms=3100, ee_ms=10100, ours_ms=1000, moved_ms=1290, mismatch=0.0019)
    checks = {c["target"]: c for c in scale.scale_targets(met)}
    assert len(checks) == 3 * 8 + 4 + 2 + 1
    viewport = [c for c in checks.values() if "viewport" in c["target"]]
    assert len(viewport) == 1 and viewport[0]["measured"] is None and not viewport[0]["met"]
    assert all(c["met"] for c in checks.values() if c not in viewport)
    assert checks["2000 objects: workbench / shadow-map"]["measured"] == pytest.approx(3.1)
    assert checks["2M triangles: eevee / ssao+shadow-volume"]["measured"] == pytest.approx(10.1)
    assert checks["2000 objects: workbench / shadow-map"]["range"] == pytest.approx([3.1, 3.1])
    assert not any(c.get("noise_decides") for c in checks.values())
    # single frames on both sides of the limit: the median decides met, the range says noise could have
    noisy = copy.deepcopy(met)
    scene = scale.scene_by_role(noisy, "objects", noisy["target_objects"])
    scene["configs"]["workbench"]["times_s"] = [2.5, 3.1, 3.6]
    c = {c["target"]: c for c in scale.scale_targets(noisy)}["2000 objects: workbench / shadow-map"]
    assert c["met"] and c["noise_decides"] and c["range"] == pytest.approx([2.5, 3.6])
    assert "(noise could decide)" in "\n".join(report.scale_markdown(dict(noisy, targets=[c])))
    # the 2M mesh's Workbench limit is 2x, the others' 3x
    slower = copy.deepcopy(met)
    for s in slower["scenes"]:
        if s["kind"] != "field":
            s["configs"]["workbench"]["median_ms"] = 2500
    checks = {c["target"]: c for c in scale.scale_targets(slower)}
    assert checks["2M triangles: workbench / shadow-map"]["met"]
    assert not checks["2000 objects: workbench / shadow-map"]["met"]
    assert not checks["10000 instances: workbench / shadow-volume"]["met"]
    assert checks["2000 objects: eevee / shadow-map"]["met"]
    # a move costing 1.4x the warm frame, a 0.3 % mismatch, a refused F12: not met
    worse = _section(wb_ms=3100, ee_ms=10100, ours_ms=1000, moved_ms=1400, mismatch=0.003)
    big = scale.scene_by_role(worse, "big", worse["target_triangles"])
    big["configs"]["shadow-volume"] = {"error": "above the triangle limit"}
    checks = {c["target"]: c for c in scale.scale_targets(worse)}
    assert not checks["2000 objects: one moved, F12 / warm F12, shadow-map"]["met"]
    assert not checks["49 meshes, 60 m floor, sun: shadow-map mismatch"]["met"]
    assert checks["49 meshes, 60 m floor, sun: shadow-map interior mismatch"]["met"]
    refused = checks["2M triangles: workbench / shadow-volume"]
    assert refused["measured"] is None and not refused["met"]
    assert checks["2M triangles: workbench / shadow-map"]["met"]


def test_scaling_rows_and_readme_rows():
    sc = _section(wb_ms=3000, ee_ms=12000, ours_ms=1500, moved_ms=1500, mismatch=0.001)
    for s in sc["scenes"]:  # frame time growing by 2 ms an object on the object scenes
        if s["kind"] == "objects":
            s["configs"]["shadow-map"]["median_ms"] = 100 + 2 * s["objects"]
    rows = scale.scaling_rows(sc)
    sm = [r for r in rows if r["kind"] == "objects" and r["config"] == "shadow-map"]
    assert len(sm) == 4 and all(r["slope"] == pytest.approx(2.0) for r in sm)
    r2000 = next(r for r in sm if r["objects"] == 2000)
    assert r2000["ms_per_object"] == pytest.approx(4100 / 2000)
    assert r2000["workbench_over"] == pytest.approx(3000 / 4100)
    big = [r for r in rows if r["kind"] == "big" and r["config"] == "eevee"]
    assert big and all(r["ms_per_mtriangles"] == pytest.approx(12000 / (r["triangles"] / 1e6)) for r in big)
    sc["scaling"], sc["targets"] = rows, scale.scale_targets(sc)
    lines = report.scale_speed_rows(sc)
    assert "| `shadow-map` | 4100 | 0.7 | 2.9 |" in lines
    assert "| `shadow-volume` | 1500 | 2.0 | 8.0 |" in lines
    assert report.scale_speed_rows(dict(sc, quick=True)) == []  # a quick run never reaches the README
    md = "\n".join(report.scale_markdown(sc))
    assert "about 50 minutes" in md
    assert "| 2000 objects | 2000 | 2000000 | 1.0 | shadow-map | 4100 |" in md


def test_one_scene_rerun_replaces_its_figures():
    old = _section(wb_ms=3100, ee_ms=10100, ours_ms=1000, moved_ms=1000, mismatch=0.001)
    new = copy.deepcopy(old)
    new["scenes"] = [copy.deepcopy(scale.scene_by_role(old, "instances", old["target_instances"]))]
    new["scenes"][0]["configs"]["shadow-map"]["median_ms"] = 2000
    new["scenes"][0]["configs"]["shadow-map"]["times_s"] = [2.0]
    new["duration_s"] = 100.0
    new["date"] = "2027-01-02 10:00:00 UTC"
    new["scenes"][0]["date"] = new["date"]
    both = scale.merged(old, new)
    assert [s["name"] for s in both["scenes"]].count("10000 instances") == 1
    assert len(both["scenes"]) == len(old["scenes"]) and both["duration_s"] == 3100.0
    # the page says how long the last run took and when each scene was measured, not the sum of every run
    assert both["last_run_s"] == 100.0
    md = "\n".join(report.scale_markdown(both))
    assert "run took 100 s" in md and f"between {old['date']} and 2027-01-02 10:00:00 UTC" in md
    checks = {c["target"]: c for c in both["targets"]}
    assert checks["10000 instances: workbench / shadow-map"]["measured"] == pytest.approx(1.55)
    assert checks["2000 objects: workbench / shadow-map"]["measured"] == pytest.approx(3.1)
    with pytest.raises(ValueError, match="no scale scene named '7 instances'"):
        scale.measure_scale(False, only=["7 instances"])


@pytest.mark.slow
def test_bench_scale_quick_run(tmp_path):
    """A real ``--scale --quick`` run: every scene and configuration timed by F12, the targets from its numbers."""
    out_json, out_md = tmp_path / "results.json", tmp_path / "benchmarks.md"
    proc = subprocess.run(
        [sys.executable, os.path.join(ROOT, "scripts", "bench.py"), "--scale", "--quick"]
        + ["--json", str(out_json), "--markdown", str(out_md)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    sc = json.loads(out_json.read_text())["scale"]
    assert sc["quick"] and (sc["width"], sc["height"]) == (160, 90)
    assert {"gpu_renderer", "blender_version"} <= set(sc["machine"])
    by_kind = {s["kind"]: s for s in sc["scenes"]}
    assert len(sc["scenes"]) == 4 and set(by_kind) == {"objects", "instances", "big", "field"}
    assert sc["scenes"][0]["kind"] == "field"  # the quickest target scene first
    labels = set(scale.TECHNIQUES) | set(scale.PEERS)
    timed = [by_kind[k] for k in ("objects", "instances", "big")]
    for s in timed:
        assert "error" not in s and set(s["configs"]) == labels, s
        for label, c in s["configs"].items():
            assert "error" not in c, (s["name"], label, c)
            assert c["n"] == len(c["times_s"]) >= 1 and c["median_ms"] > 0 and c["cold_ms"] > 0
            assert min(c["times_s"]) * 1000 <= c["median_ms"] <= max(c["times_s"]) * 1000
    objects, instances, big = timed
    assert instances["max_triangles"] == scale.INSTANCE_LIMIT
    assert objects["objects"] == 20 and objects["triangles"] > 20 * 12
    assert instances["instances"] == 49 and instances["triangles"] == 49 * instances["mesh_triangles"]
    assert instances["mesh_triangles"] == 1984
    assert 18_000 < big["triangles"] < 22_000
    assert set(objects["moved"]) == set(scale.TECHNIQUES)
    for m in objects["moved"].values():
        # the moved F12s over the unchanged F12s they were paired with (not the block's warm F12s)
        assert len(m["times_s"]) == len(m["paired_warm_s"]) >= scale_child.MOVED_PAIRS
        assert m["ratio_to_warm"] == pytest.approx(m["median_ms"] / (statistics.median(m["paired_warm_s"]) * 1000))
    field = by_kind["field"]
    assert field["objects"] == 49 and 0 <= field["shadow"]["mismatch"] < 0.05
    assert field["shadow"]["pixels"] > 1000  # the sun lights most of the floor
    # the targets are worked out from the numbers: recomputing them gives the file's, each against its limit
    assert sc["targets"] == scale.scale_targets(sc)
    for c in sc["targets"]:
        if c["measured"] is not None:
            assert c["met"] == (c["measured"] >= c["limit"] if c["higher_is_better"] else c["measured"] <= c["limit"])
    wb = {c["target"]: c["measured"] for c in sc["targets"]}["20 objects: workbench / shadow-map"]
    assert wb == pytest.approx(
        objects["configs"]["workbench"]["median_ms"] / objects["configs"]["shadow-map"]["median_ms"]
    )
    md = out_md.read_text()
    assert "## Scale: F12 on the scenes users build" in md and "### Scaling table" in md
    assert "### One object moved, F12 again" in md and "### A sun over a 60 m floor" in md
    assert (
        proc.stdout.strip()
        .splitlines()[-len([c for c in sc["targets"] if not c["met"]]) - 1]
        .startswith("scale targets:")
    )
