"""Fuzzing (issue 14, item 4): a fixed, seeded sample of mutated real meshes and hostile files.

Each must render (PNG and sidecar written) or be refused by exactly one stderr line naming the
file, with exit code 2 and nothing of it written; the same files in one multi-file call give the
same outcome each.  ``scripts/fuzz.py --count 1000`` runs more (and catches signals in a child).
"""

from __future__ import annotations

from conftest import ASSETS

from shadow_addon.reference import fuzz

SAMPLE = 230  # ten rounds over every mutation and hostile kind


def test_fixed_fuzz_sample_renders_or_is_refused_in_one_line(tmp_path, gpu_ready):
    meshes = fuzz.base_meshes(ASSETS)
    case_list = list(fuzz.cases(14, SAMPLE, meshes))
    assert len(case_list) == SAMPLE and len({c.name for c in case_list}) == SAMPLE
    summary = fuzz.run_cases(case_list, str(tmp_path))
    assert summary["anomalies"] == []
    counts = summary["counts"]
    assert counts["crashed"] == 0 and counts["rendered"] + counts["refused"] + counts["skipped"] == SAMPLE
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
