"""Fuzzing (issue 14, item 4): a fixed, seeded sample of mutated real meshes and hostile files.

Each must render (PNG and sidecar written) or be refused by exactly one stderr line naming the
file, with exit code 2 and nothing of it written; the same files in one multi-file call give the
same outcome each.  ``scripts/fuzz.py --count 1000`` runs more (and catches signals in a child).
Issue 26, item 1: every case runs under a time limit (a timeout is an anomaly), and the sample
includes generated huge holes and flat grids at moderate sizes (a 2,000-vertex hole, a 150x150 grid).
"""

from __future__ import annotations

from conftest import ASSETS

from shadow_addon.reference import fuzz

SAMPLE = 250  # ten rounds over every mutation and hostile kind


def test_fixed_fuzz_sample_renders_or_is_refused_in_one_line(tmp_path, gpu_ready):
    meshes = fuzz.base_meshes(ASSETS)
    case_list = list(fuzz.cases(14, SAMPLE, meshes))
    assert len(case_list) == SAMPLE and len({c.name for c in case_list}) == SAMPLE
    assert {"big_hole", "flat_grid"} <= {c.kind for c in case_list}
    summary = fuzz.run_cases(case_list, str(tmp_path), time_limit=fuzz.CASE_SECONDS)
    assert summary["anomalies"] == []
    counts = summary["counts"]
    assert counts["crashed"] == 0 and counts["timeout"] == 0
    assert counts["rendered"] + counts["refused"] + counts["skipped"] == SAMPLE
    assert counts["rendered"] > 50 and counts["refused"] > 50  # the sample exercises both outcomes
    kinds = {c.kind for c in case_list}
    assert len(kinds) == len(fuzz.MUTATIONS) + len(fuzz.SPECIAL_KINDS)


def test_cases_are_reproducible():
    meshes = fuzz.base_meshes(ASSETS)
    a = [(c.name, c.data) for c in fuzz.cases(3, 40, meshes)]
    b = [(c.name, c.data) for c in fuzz.cases(3, 40, meshes)]
    assert a == b and a != [(c.name, c.data) for c in fuzz.cases(4, 40, meshes)]


def test_the_checker_sees_a_traceback(tmp_path, gpu_ready, monkeypatch):
    """The fuzz check itself can fail: a loader that raises a Python error is reported."""
    from shadow_addon import cli

    def broken(*a, **k):
        raise IndexError("index 7 is out of bounds for axis 0 with size 3")

    monkeypatch.setattr(cli, "load_obj", broken)
    case = fuzz.Case("broken", data=b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    summary = fuzz.run_cases([case], str(tmp_path))
    assert summary["anomalies"] and "broken" in summary["anomalies"][0]


def test_generated_holes_and_grids_have_their_sizes():
    """The suite's sizes stay moderate; ``large`` reaches what scans and CAD exports have."""
    import random

    import numpy as np

    from shadow_addon.core.obj_reader import parse

    for sizes, hole, grid in ((fuzz.SIZES, 2000, 150), (fuzz.LARGE_SIZES, 20_000, 400)):
        one = {"hole": (hole,), "grid": (grid,)}
        dome = parse(fuzz.m_big_hole(random.Random(1), b"", one))
        t = dome.triangles
        edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
        _, count = np.unique(edges, axis=0, return_counts=True)
        assert np.count_nonzero(count == 1) == hole  # one hole, ``hole`` edges round
        flat = parse(fuzz.m_flat_grid(random.Random(2), b"", one))
        assert len(flat.triangles) == 2 * grid * grid
        assert max(sizes["hole"]) >= hole and max(sizes["grid"]) >= grid
    assert max(fuzz.SIZES["hole"]) <= 2000 and max(fuzz.SIZES["grid"]) <= 150


def test_a_case_past_its_time_limit_is_an_anomaly(tmp_path, gpu_ready, monkeypatch):
    """The time limit itself can fail a case: a render that hangs is stopped and reported, the next case runs."""
    import time

    from shadow_addon import cli

    real = cli.load_obj

    def slow(path, *a, **k):
        if "hangs" in path:
            time.sleep(30)
        return real(path, *a, **k)

    monkeypatch.setattr(cli, "load_obj", slow)
    tri = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
    t0 = time.perf_counter()
    summary = fuzz.run_cases([fuzz.Case("hangs", data=tri), fuzz.Case("fine", data=tri)], str(tmp_path), time_limit=1)
    assert time.perf_counter() - t0 < 20
    assert summary["results"] == {"hangs": "timeout", "fine": "rendered"}
    assert len(summary["anomalies"]) == 1 and "hangs" in summary["anomalies"][0] and "1 s" in summary["anomalies"][0]
