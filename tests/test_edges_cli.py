"""Issue 26 items 4, 5, 7 and issue 25's render.py items: interrupts, output names, arguments."""

from __future__ import annotations

import os
import re

import pytest
from conftest import ROOT, asset

from shadow_addon import cli

RENDER = os.path.join(ROOT, "scripts", "render.py")
README = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()


def run_cli(args, capsys):
    code = cli.main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def parse_exit(args, capsys) -> tuple[int, str]:
    """An argument error ends argparse's way (SystemExit); its code and stderr."""
    with pytest.raises(SystemExit) as info:
        cli.main([str(a) for a in args])
    return info.value.code, capsys.readouterr().err


# -- item 7: arguments ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "value, problem",
    [("0x0", "size must be positive"), ("axb", "must look like 640x480"), ("-5x10", "size must be positive")],
)
def test_malformed_size_is_one_line_without_usage(tmp_path, capsys, value, problem):
    code, err = parse_exit(["--size", value, "--out", tmp_path], capsys)
    assert code == 2 and problem in err and value in err, err
    assert len(err.strip().splitlines()) == 1 and "usage:" not in err, err
    assert os.listdir(tmp_path) == []


def test_every_argparse_error_is_one_line(tmp_path, capsys):
    for args in (["--lights", "abc"], ["--bogus"], ["--technique"], ["--size"]):
        code, err = parse_exit([*args, "--out", tmp_path], capsys) if args[-1] != "--size" else parse_exit(args, capsys)
        assert code == 2 and len(err.strip().splitlines()) == 1 and "usage:" not in err, (args, err)


def test_dash_values_reach_their_option_but_options_stay_options():
    p = cli.build_parser()
    assert cli.attach_dash_values(p, ["--size", "-5x10", "--quiet"]) == ["--size=-5x10", "--quiet"]
    assert cli.attach_dash_values(p, ["--camera", "-1", "--out", "o"]) == ["--camera=-1", "--out", "o"]
    assert cli.attach_dash_values(p, ["--out", "--quiet"]) == ["--out", "--quiet"]  # an option is not a value
    assert cli.attach_dash_values(p, ["-o", "-x.obj"]) == ["-o", "-x.obj"]  # -o takes many: untouched


def test_empty_technique_is_refused(tmp_path, capsys, gpu_ready):
    code, out, err = run_cli(["--technique", "", "--size", "16x12", "--out", tmp_path], capsys)
    assert code == 2 and "--technique is empty" in err and len(err.strip().splitlines()) == 1, err
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize(
    "spec, problem",
    [
        ("spot:radius=-1", "radius must be >= 0, got -1"),
        ("sun:radius=-0.5", "radius must be >= 0"),
        ("area:size=0", "an area light needs size > 0"),
        ("area", "an area light needs size > 0"),
        ("area:size=-2", "size must be >= 0"),
    ],
)
def test_negative_radius_and_zero_area_are_refused(tmp_path, capsys, gpu_ready, spec, problem):
    code, _, err = run_cli(["--light", spec, "--size", "16x12", "--out", tmp_path], capsys)
    assert code == 2 and problem in err and spec in err and len(err.strip().splitlines()) == 1, err
    assert os.listdir(tmp_path) == []


def test_every_exit_code_is_in_help_and_readme():
    text = " ".join(cli.build_parser().format_help().split())
    for code, what in cli.EXIT_CODES:
        assert f"{code} {what}" in text, code
        row = re.search(rf"^\| `{code}` \|(.*)$", README, re.M)
        assert row, f"exit code {code} is not in the README's table"
    assert {c for c, _ in cli.EXIT_CODES} == {0, 1, 2, 3, 130, 143}


# -- item 5: output names and the output folder -------------------------------------------------


def test_same_stem_in_two_folders_gets_two_names_and_the_summary_says_so(tmp_path, capsys, gpu_ready):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "bunny.obj").write_bytes(open(asset("dodecahedron.obj"), "rb").read())
    out = tmp_path / "o"
    a, b = tmp_path / "a" / "bunny.obj", tmp_path / "b" / "bunny.obj"
    code, stdout, err = run_cli(["-o", a, b, "--size", "24x18", "--out", out], capsys)
    assert code == 0, err
    assert sorted(os.listdir(out)) == ["b-bunny_none.json", "b-bunny_none.png", "bunny_none.json", "bunny_none.png"]
    last = stdout.strip().splitlines()[-1]
    assert last.startswith(f"render.py: wrote 4 files to {out}{os.sep}: bunny_none.png, bunny_none.json, b-bunny_none")
    assert f"{b} shares the stem 'bunny' with an earlier input, so its files are named b-bunny_*" in last
    import json

    assert json.loads((out / "b-bunny_none.json").read_text())["stem"] == "b-bunny"


def test_unique_stems_fall_back_to_numbers_and_fold_case():
    from shadow_addon.output.naming import unique_stems

    stems, notes = unique_stems(["/x/m.obj", "/x/M.ply", "/y/m.obj", "/x/m.stl", "/r/x-m.obj", "/q.obj"])
    assert stems == ["m", "x-M", "y-m", "m-2", "r-x-m", "q"]
    assert (
        len(notes) == 4
        and notes[2] == "/x/m.stl shares the stem 'm' with an earlier input, so its files are named m-2_*"
    )


def test_empty_out_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(["--out", "", "--size", "16x12"], capsys)
    assert code == 2 and "--out '' names no folder" in err and len(err.strip().splitlines()) == 1, err
    assert os.listdir(tmp_path) == []


def test_out_naming_a_file_says_so(tmp_path, capsys):
    target = tmp_path / "out.txt"
    target.write_text("keep me")
    code, _, err = run_cli(["--out", target, "--size", "16x12"], capsys)
    assert code == 2 and f"--out {target}: is a file, not a folder" in err and len(err.strip().splitlines()) == 1
    assert target.read_text() == "keep me" and sorted(os.listdir(tmp_path)) == ["out.txt"]


def _read_only_folder(tmp_path) -> str:
    """A folder no file can be written to, even by root: chmod 555, else sysfs; else skip."""
    import tempfile

    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    for candidate in (str(ro), "/sys"):
        try:
            fd, probe = tempfile.mkstemp(dir=candidate)
        except OSError:
            return candidate
        os.close(fd)
        os.unlink(probe)
    pytest.skip("no read-only folder on this machine")


def test_read_only_out_is_found_before_rendering_and_named(tmp_path, capsys):
    folder = _read_only_folder(tmp_path)
    try:
        code, stdout, err = run_cli(["-o", asset("suzanne.obj"), "--out", folder, "--size", "16x12"], capsys)
    finally:
        (tmp_path / "ro").chmod(0o755)
    assert code == 2 and f"--out {folder}: cannot write to the output folder" in err, err
    assert len(err.strip().splitlines()) == 1 and ".tmp" not in err and "probe" not in err
    assert "done in" not in stdout  # refused before the render, not after it


# -- item 4: interrupts ---------------------------------------------------------------------------


def _render_child(out, *extra):
    import subprocess
    import sys

    meshes = [asset(n) for n in ("stanford-bunny.obj", "fandisk.obj", "spot.obj", "teapot.obj")]
    args = [sys.executable, RENDER, "-o", *meshes, "--technique", "all", "--passes", "--size", "160x120"]
    return subprocess.Popen(
        [*args, "--out", str(out), *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _whole_sets(out) -> list[str]:
    """The folder holds only whole renders: every PNG with its sidecar and NPZ, no temporary."""
    names = sorted(os.listdir(out))
    assert not [n for n in names if n.startswith(".") or ".tmp" in n], names
    bases = {n.rsplit(".", 1)[0] for n in names}
    renders = {b for b in bases if not b.endswith("_volumes")}
    for base in renders:
        assert {f"{base}.png", f"{base}.json", f"{base}.npz"} <= set(names), (base, names)
    assert len(names) == 3 * len(renders), names
    return sorted(renders)


@pytest.mark.parametrize(
    "sig, when, code, words",
    [
        ("SIGTERM", "first", 143, "stopped by SIGTERM"),
        ("SIGINT", "first", 130, "interrupted by Ctrl-C (SIGINT)"),
        ("SIGTERM", "temporary", 143, "stopped by SIGTERM"),
        ("SIGINT", "temporary", 130, "interrupted by Ctrl-C (SIGINT)"),
    ],
)
def test_a_signal_mid_run_leaves_whole_renders_one_line_and_its_exit_code(tmp_path, sig, when, code, words):
    """A real child killed after its first render landed, or while a temporary file is on disk."""
    import signal
    import time

    out = tmp_path / "out"
    out.mkdir()
    proc = _render_child(out)
    deadline = time.monotonic() + 240
    while proc.poll() is None and time.monotonic() < deadline:
        names = os.listdir(out)
        if when == "first" and any(n.endswith(".json") for n in names):
            break
        if when == "temporary" and any(".tmp" in n for n in names):
            break
        time.sleep(0.002)
    assert proc.poll() is None, "the run ended before the signal"
    proc.send_signal(getattr(signal, sig))
    stdout, stderr = proc.communicate(timeout=240)
    assert proc.returncode == code, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and str(out) in lines[0], stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr
    renders = _whole_sets(out)
    assert 1 <= len(renders) < 4 * 5  # stopped part-way: some renders whole, not all


def test_output_set_is_whole_or_absent(tmp_path):
    """An error inside the set removes every temporary and no file of the set appears."""
    import numpy as np

    from shadow_addon.output import files

    with pytest.raises(RuntimeError):
        with files.OutputSet() as out:
            out.json(str(tmp_path / "a.json"), {"x": 1})
            out.npz(str(tmp_path / "a.npz"), {"p": np.zeros(3)})
            raise RuntimeError("the render failed after two files")
    assert os.listdir(tmp_path) == [] and not files._TEMPS
    with files.OutputSet() as out:
        out.json(str(tmp_path / "a.json"), {"x": 1})
        out.npz(str(tmp_path / "a.npz"), {"p": np.zeros(3)})
        assert sorted(os.listdir(tmp_path))[0].startswith(".a.json.")  # temporaries until the set is whole
    assert sorted(os.listdir(tmp_path)) == ["a.json", "a.npz"]


# -- issue 25: a mesh named twice renders once ----------------------------------------------------


def test_a_mesh_named_twice_renders_once(tmp_path, capsys, gpu_ready):
    folder = tmp_path / "assets"
    folder.mkdir()
    for name in ("suzanne.obj", "dodecahedron.obj"):
        (folder / name).write_bytes(open(asset(name), "rb").read())
    os.symlink(folder / "suzanne.obj", tmp_path / "link.obj")
    out = tmp_path / "o"
    args = ["-o", folder / "suzanne.obj", str(folder / "*.obj"), f"{folder}/./suzanne.obj", tmp_path / "link.obj"]
    code, stdout, err = run_cli([*args, "--size", "24x18", "--out", out], capsys)
    assert code == 0, err
    assert stdout.count("done in") == 2 and "shares the stem" not in stdout
    assert sorted(os.listdir(out)) == [
        "dodecahedron_none.json",
        "dodecahedron_none.png",
        "suzanne_none.json",
        "suzanne_none.png",
    ]


# -- issue 25: a setting of a technique not rendered is refused -----------------------------------


@pytest.mark.parametrize(
    "args, problem",
    [
        (["--technique", "none", "--sm-size", "1024"], "--sm-size is a setting of shadow-map, which --technique none"),
        (["--technique", "ssao", "--sm-filter", "hard"], "--sm-filter is a setting of shadow-map"),
        (["--technique", "shadow-map", "--ao-radius", "1", "--ao-bias", "0.1"], "--ao-radius, --ao-bias are settings"),
        (["--technique", "shadow-map+ssao", "--sv-samples", "4"], "--sv-samples is a setting of shadow-volume"),
    ],
)
def test_a_setting_of_a_technique_not_rendered_is_refused(tmp_path, capsys, args, problem):
    code, _, err = run_cli([*args, "--size", "16x12", "--out", tmp_path], capsys)
    assert code == 2 and problem in err and len(err.strip().splitlines()) == 1, err
    assert os.listdir(tmp_path) == []


def test_settings_of_rendered_techniques_pass_and_scene_refuses_ignored_ones(tmp_path, capsys, gpu_ready):
    code, _, err = run_cli(["--technique", "all", "--sm-size", "512", "--ao-radius", "0.4", "--size", "16x12",
                            "--out", tmp_path], capsys)  # fmt: skip
    assert code == 0, err
    side = tmp_path / "default_shadow-map.json"
    code, _, err = run_cli(["--scene", side, "--sm-filter", "hard", "--out", tmp_path / "again"], capsys)
    assert code == 2 and "--scene re-renders its sidecar's own settings" in err, err
    code, _, err = run_cli(["--scene", side, "--technique", "shadow-map", "--sm-filter", "hard",
                            "--out", tmp_path / "again"], capsys)  # fmt: skip
    assert code == 0, err
