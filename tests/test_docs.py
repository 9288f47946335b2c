"""What the README promises (issue 14, items 7 and 8): options, output names, commands, first run, no trimesh."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest
from conftest import ROOT, render_without_trimesh

from shadow_addon import cli
from shadow_addon.render import registry

README = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()


def _options_table() -> dict[str, str]:
    """README option rows: every flag spelled in the first cell -> the whole row."""
    rows = {}
    for line in README.splitlines():
        m = re.match(r"\|\s*`([^`]+)`\s*\|", line)
        if m:
            for flag in re.findall(r"--?[a-z][a-z0-9-]*", m.group(1)):
                rows[flag] = line
    return rows


def _help_default(text: str) -> str | None:
    """The default a --help text shows: '(default X)', '(default: X)' or a bare '(X)' at the end."""
    m = re.search(r"\(default:? ([^()]+)\)", text)
    if m:
        return m.group(1).strip()
    m = re.search(r"\(([^() ]+)\)\s*$", text)
    return m.group(1) if m else None


def _technique_flags() -> dict[str, str]:
    """Flag -> the doc page of its technique (``docs/<module>.md``, the module under ``passes``)."""
    flags = {}
    for cls in registry.REGISTRY.values():
        page = os.path.join(ROOT, "docs", cls.__module__.split(".")[2] + ".md")
        flags.update({s.flag: page for s in cls.SETTINGS if s.flag})
    return flags


def test_every_flag_of_help_is_in_the_options_table_with_its_default():
    """The README's table holds every general flag; a technique's flag is there or on its own doc page, so a new
    technique documents its options on its page without editing the README."""
    rows = _options_table()
    technique_flags = _technique_flags()
    actions = [a for a in cli.build_parser()._actions if a.option_strings and "-h" not in a.option_strings]
    assert len(actions) > 20
    checked = 0
    for action in actions:
        flag = max(action.option_strings, key=len)
        if flag not in rows and flag in technique_flags:
            page = technique_flags[flag]
            assert os.path.exists(page) and flag in open(page, encoding="utf-8").read(), f"{flag}: not in {page}"
            continue
        assert flag in rows, f"{flag} is not in the README's options table"
        default = _help_default(action.help or "")
        if default is not None:
            assert default in rows[flag], f"{flag}: --help shows default {default!r}, the README row does not"
            checked += 1
    assert checked >= 12  # most flags show a default


def test_light_and_camera_keys_are_in_the_readme_with_their_defaults():
    """--light / --camera keys come from one table (core.scene); --help shows it, the README rows say the same."""
    from shadow_addon.core.scene import CAMERA_PLACEMENT, LIGHT_PLACEMENT

    rows = _options_table()
    helps = {a.option_strings[-1]: a.help for a in cli.build_parser()._actions if a.option_strings}
    for flag, table in (("--light", LIGHT_PLACEMENT), ("--camera", CAMERA_PLACEMENT)):
        for key in table:
            assert f"`{key.key}" in rows[flag], f"{flag}: key {key.key} is not in the README row"
            if key.default is not None:  # numbers: the same default in the row, right after the key
                after = rows[flag].split(f"`{key.key}", 1)[1][:120]
                assert f"default {key.shown_default}" in after, f"{flag} {key.key}: README default"
            assert key.describe() in helps[flag], f"{flag} {key.key}: --help"


def test_help_default_parser_reads_what_argparse_prints():
    assert _help_default("image size (default 800x600)") == "800x600"
    assert _help_default("OBJ file(s) to render (default: the built-in dodecahedron)") == "the built-in dodecahedron"
    assert _help_default("samples per pixel, 1..256 (64)") == "64"
    assert _help_default("cull front faces") is None


def test_output_names_of_combinations_are_as_documented():
    assert registry.technique_label(registry.parse_technique("ssao+shadow-map")) == "shadow-map+ssao"
    assert "`--technique ssao+shadow-map` writes `<stem>_shadow-map+ssao.png`" in README
    documented = re.search(r"`--technique all` writes (.*?) \(each", README, re.S).group(1)
    names = re.findall(r"`<stem>_([^`]+)`", documented)
    # the rule (each alone, then AO with each shadow technique) for the techniques the README names: a technique
    # added to the registry joins the list without a README edit
    named = {n for name in names for n in name.split("+")}
    assert {c.name for c in registry.TECHNIQUES} <= named
    assert names == [registry.technique_label(t) for t in registry.expand_all() if set(t) <= named]
    # the README's pictures are what those names give for the default scene
    for image in re.findall(r"docs/images/default_([a-z+-]+)\.png", README):
        assert os.path.exists(os.path.join(ROOT, "docs", "images", f"default_{image}.png")), image


def test_every_command_the_docs_name_exists():
    """A figure the docs quote names the command that produces it; every such command is in the repository."""
    docs = {"README.md": README}
    for name in os.listdir(os.path.join(ROOT, "docs")):
        if name.endswith(".md"):
            docs[name] = open(os.path.join(ROOT, "docs", name), encoding="utf-8").read()
    for name, text in docs.items():
        for script in set(re.findall(r"scripts/([a-z_]+\.py)", text)):
            assert os.path.exists(os.path.join(ROOT, "scripts", script)), f"{name} names scripts/{script}"
        if re.search(r"\d+(\.\d+)? ?(%|ms\b)", text):  # quotes figures: says where they come from
            assert re.search(r"scripts/[a-z_]+\.py|tests?/|test suite|the tests", text), f"{name} quotes figures"
    assert "scripts/fuzz.py --count 1000" in README


def test_make_render_renders_shadows_and_ao_by_default():
    make = ["make", "--no-print-directory", "-n"]  # under `make test`, a nested make would print directories
    proc = subprocess.run([*make, "render"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    line = next(ln for ln in proc.stdout.splitlines() if "scripts/render.py" in ln)
    technique = re.search(r"--technique (\S+)", line).group(1)
    names = registry.parse_technique(technique)
    kinds = {registry.REGISTRY[n].kind for n in names}
    assert kinds == {"shadow", "ao"}, technique
    proc = subprocess.run([*make, "render", "ARGS=--technique ssao"], cwd=ROOT, capture_output=True, text=True)
    assert proc.stdout.strip().splitlines()[-1].endswith("--technique ssao")  # ARGS come last and win


def test_render_ends_by_printing_the_folder_and_files(tmp_path, capsys, gpu_ready):
    code = cli.main(["--technique", "ssao+shadow-volume", "--size", "32x24", "--out", str(tmp_path)])
    out = capsys.readouterr().out.strip().splitlines()
    assert code == 0
    names = "default_shadow-volume+ssao.png, default_shadow-volume+ssao.json"
    assert out[-1] == f"render.py: wrote 2 files to {tmp_path}{os.sep}: {names}"
    assert sorted(os.listdir(tmp_path)) == ["default_shadow-volume+ssao.json", "default_shadow-volume+ssao.png"]


def test_render_runs_where_trimesh_cannot_be_imported(tmp_path):
    """Item 8a: a stock Blender's Python has no trimesh; every OBJ path works without it."""
    obj = os.path.join(ROOT, "assets", "spot.obj")
    args = ["-o", obj, "--technique", "ssao+shadow-volume", "--size", "48x36", "--out", str(tmp_path / "o")]
    proc = render_without_trimesh(tmp_path, *args)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "trimesh" not in proc.stderr
    assert sorted(os.listdir(tmp_path / "o")) == ["spot_shadow-volume+ssao.json", "spot_shadow-volume+ssao.png"]


def test_bench_quick_writes_beside_the_committed_results():
    sys.path.insert(0, os.path.join(ROOT, "scripts"))
    try:
        import bench
    finally:
        sys.path.pop(0)
    full = bench.output_paths(False)
    quick = bench.output_paths(True)
    assert full == (os.path.join(ROOT, "bench", "results.json"), os.path.join(ROOT, "docs", "benchmarks.md"))
    assert quick == (
        os.path.join(ROOT, "bench", "results.quick.json"),
        os.path.join(ROOT, "docs", "benchmarks.quick.md"),
    )
    assert bench.output_paths(True, "x.json", "y.md") == ("x.json", "y.md")


@pytest.mark.parametrize("name", ["fandisk", "rocker-arm", "spot", "stanford-bunny", "suzanne", "teapot"])
def test_test_meshes_ship_with_their_origins(name):
    assert os.path.getsize(os.path.join(ROOT, "assets", f"{name}.obj")) > 10_000
    readme = open(os.path.join(ROOT, "assets", "README.md"), encoding="utf-8").read()
    row = next(ln for ln in readme.splitlines() if ln.startswith(f"| {name}.obj"))
    assert row.count("|") >= 6 and row.split("|")[-2].strip()  # an origin (and licence) column filled in


def test_readme_speed_table_is_the_committed_benchmark():
    """The README's speed table is what bench/results.json says (scripts/bench.py writes both in one run)."""
    import json

    from shadow_addon.reference import bench

    with open(os.path.join(ROOT, "bench", "results.json"), encoding="utf-8") as fh:
        results = json.load(fh)
    assert bench.SPEED_BEGIN in README and bench.SPEED_END in README
    assert bench.with_speed_table(README, results) == README
    # every technique and combination has a row, with its ratios to Workbench and EEVEE
    table = bench.speed_table(results)
    for label in results["techniques"]:
        assert f"| `{label}` |" in table
