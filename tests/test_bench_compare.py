"""scripts/bench.py --quick and scripts/compare.py: their files, fields and tiles."""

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


@pytest.mark.slow
def test_bench_quick_writes_every_field(tmp_path):
    out_json, out_md = tmp_path / "results.json", tmp_path / "benchmarks.md"
    proc = subprocess.run(
        [
            sys.executable,
            os.path.join(ROOT, "scripts", "bench.py"),
            "--quick",
            "--json",
            out_json,
            "--markdown",
            out_md,
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    r = json.loads(out_json.read_text())
    assert {"machine", "frames", "mesh_prep", "memory", "peers", "duration_s", "techniques"} <= set(r)
    assert {"gpu_renderer", "blender_version", "cpus", "platform"} <= set(r["machine"])
    techniques = set(r["techniques"])
    assert "none" in techniques
    for row in r["frames"]:
        assert row["frame_ms"] > 0 and row["ratio_to_none"] > 0 and "gbuffer" in row["passes_ms"]
    assert {row["technique"] for row in r["frames"]} == techniques
    assert {row["lights"] for row in r["frames"]} == {1, 4}
    assert {p["engine"] for p in r["peers"]} == {"workbench", "eevee", "cycles"}
    for p in r["peers"]:
        assert 0.0 <= p["shadow"]["mismatch"] <= 1.0 and p["frame_ms"] > 0
        assert set(p["ratio_to_ours"]) == techniques
    # Cycles is the ground truth's peer: its hard shadows agree with the ray-cast oracle
    cycles = next(p for p in r["peers"] if p["engine"] == "cycles")
    assert cycles["shadow"]["interior_mismatch"] < 0.005 and cycles["ao"]["correlation"] > 0.8
    assert [p["triangles"] for p in r["mesh_prep"]] == sorted(p["triangles"] for p in r["mesh_prep"])
    for row in r["memory"]:  # every technique reports the GPU bytes it holds; the bare render holds none
        assert (row["technique_bytes"] > 0) == (row["technique"] != "none"), row
    by = {(m["technique"], m["lights"]): m["technique_bytes"] for m in r["memory"]}
    assert by[("shadow-map", 4)] > by[("shadow-map", 1)]  # a depth layer and a visibility layer per light
    # issue 15's section: the bunny at 1280x720 (spot rig 1, 4, 8 lights; 4 point lights) and sphere-1M
    target_rows = {(f["scene"], f["lights"], f["rig"], f["technique"]) for f in r["target_frames"]}
    for rig, lights in (("spot", 1), ("spot", 4), ("spot", 8), ("point", 4)):
        for t in techniques | {"ssao (horizon)"}:
            assert ("stanford-bunny", lights, rig, t) in target_rows
    assert ("sphere-1M", 8, "spot", "shadow-volume") in target_rows
    tp = r["target_peers"]
    assert (tp["width"], tp["height"], tp["lights"]) == (1280, 720, 4)
    assert {e["engine"] for e in tp["engines"]} == {"workbench", "eevee"}
    for e in tp["engines"]:
        assert set(e["ratio_to_ours"]) == techniques | {"ssao (horizon)"}
    fidelity = {t["technique"]: t for t in tp["ours"]}
    assert fidelity["shadow-volume"]["shadow"]["mismatch"] < 0.001  # exact, on the bench's own scene too
    assert fidelity["ssao"]["ao"]["correlation"] > 0.8
    names = [c["target"] for c in r["targets"]]
    assert len(names) == len(set(names)) and all(isinstance(c["met"], bool) for c in r["targets"])
    assert any(n.startswith("eevee / ") for n in names) and any(n.startswith("shadow-map x bare") for n in names)
    scaled = {s["technique"]: s for s in r["scaling"]}
    assert set(scaled) == techniques - {"none"}
    assert scaled["shadow-map"]["ms_per_light"]["stanford-bunny"] > 0  # every light adds a depth and a lookup pass
    md = out_md.read_text()
    assert "## Frame time by technique" in md and "## Blender's engines" in md
    assert "## Targets" in md and "## Scaling" in md and "## Blender's engines on the bunny" in md
    assert "x" in proc.stdout.strip().splitlines()[-1]  # the short table comes last


def test_compare_sheet_tiles_match_individual_renders(tmp_path, capsys, gpu_ready):
    sys.path.insert(0, os.path.join(ROOT, "scripts"))
    try:
        import compare as compare_script
    finally:
        sys.path.pop(0)
    mesh = asset("suzanne.obj")
    light = "point:elev=50:azim=30:dist=4:color=1,0.45,0.35"
    assert (
        compare_script.main(["-o", mesh, "--light", light, "--size", "160x120", "--out", str(tmp_path), "--no-peers"])
        == 0
    )
    sheet = read_png(str(tmp_path / "suzanne_sheet.png"))
    figures = json.loads((tmp_path / "suzanne_sheet.json").read_text())
    boxes = {(b["source"], b["col"]): b for b in figures["tiles"]}

    def crop(b):
        return sheet[b["y"] : b["y"] + b["h"], b["x"] : b["x"] + b["w"], :3]

    techniques = ["none"] + [s for s, c in boxes if c == 0 and s != "none"]
    for tech in techniques:
        code = cli.main(
            [
                "-o",
                mesh,
                "--light",
                light,
                "--size",
                "160x120",
                "--out",
                str(tmp_path / "r"),
                "--technique",
                tech,
                "--quiet",
            ]
        )
        assert code == 0
        single = read_png(str(tmp_path / "r" / f"suzanne_{tech}.png"))[..., :3]
        np.testing.assert_array_equal(crop(boxes[(tech, 0)]), single, err_msg=tech)
    # every shadow technique (and only those) has a visibility tile and an error tile with its figures
    from shadow_addon.render import registry as passes

    shadowing = {t for t in techniques if any(passes.REGISTRY[n].kind == "shadow" for n in t.split("+") if n != "none")}
    assert len(shadowing) >= 2
    assert {t for t, e in figures["methods"].items() if "shadow_light0" in e} == shadowing
    for tech in shadowing:
        assert (tech, 1) in boxes and (tech, 2) in boxes
        m = figures["methods"][tech]["shadow_light0"]
        assert m["shadowed_fraction"] > 0.01 and m["interior_mismatch"] < 0.002, (tech, m)
    # labels are drawn in the strips above the tiles: the strip has light text pixels
    b = boxes[("none", 0)]
    strip = sheet[b["y"] - 20 : b["y"], b["x"] : b["x"] + b["w"], :3]
    assert (strip.max(axis=-1) > 150).sum() > 30
    # every label fits its 160-pixel tile whole: wrapped at spaces, no figure cut, no ellipsis
    from shadow_addon.reference import compare

    measure = compare._measure()
    long = [b["label"] for b in figures["tiles"] if measure(b["label"]) > b["w"] - 4]
    assert long, "no label needed wrapping at 160 pixels: the test would not test anything"
    for b in figures["tiles"]:
        lines = compare.wrap_label(b["label"], b["w"] - 4, measure)
        assert "".join(lines).replace(" ", "") == b["label"].replace(" ", ""), lines  # nothing cut
        assert all(measure(line) <= b["w"] - 4 for line in lines), lines
    # the strips grew for the wrapped lines: tiles of one column sit further apart than one-line strips would
    ys = sorted({b["y"] for b in figures["tiles"] if b["col"] == 0})
    assert ys[1] - ys[0] > 120 + compare.LABEL_HEIGHT + compare.GAP


def test_wrap_label_breaks_at_spaces_and_cuts_only_what_cannot_fit():
    from shadow_addon.reference.compare import wrap_label

    def measure(text):
        return 7 * len(text)

    assert wrap_label("mismatch 0.24%, interior 0.003%", 1000, measure) == ["mismatch 0.24%, interior 0.003%"]
    assert wrap_label("mismatch 0.24%, interior 0.003%", 120, measure) == ["mismatch 0.24%,", "interior 0.003%"]
    lines = wrap_label("averyveryverylongword x", 70, measure)
    assert lines[0].endswith("…") and measure(lines[0]) <= 70 and lines[1] == "x"
    assert wrap_label("shadow-map+ssao: AO", 84, measure) == ["shadow-map+", "ssao: AO"]
    lines = wrap_label("a b c d e f", 7, measure, max_lines=3)
    assert lines[:2] == ["a", "b"] and len(lines) == 3 and measure(lines[2]) <= 7
