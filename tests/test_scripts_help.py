"""Issue 25: every script in scripts/ answers -h with its options and defaults, and changes nothing."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from conftest import ROOT

SCRIPTS = sorted(f for f in os.listdir(os.path.join(ROOT, "scripts")) if f.endswith(".py"))

# Runs a script as __main__ with argparse's parse_args recording every option of the parser it
# is called on (flags, default, help) into a JSON file, then parsing as usual: -h prints and exits.
RECORD = r"""
import argparse, json, runpy, sys
record, script = sys.argv[1], sys.argv[2]
real = argparse.ArgumentParser.parse_args
def parse_args(self, args=None, namespace=None):
    rows = [{"flags": a.option_strings, "default": str(a.default), "plain": a.default in (None, False, [])
             or a.default == argparse.SUPPRESS, "help": a.help, "suppressed": a.help == argparse.SUPPRESS}
            for a in self._actions if a.option_strings and "-h" not in a.option_strings]
    with open(record, "a") as fh:
        fh.write(json.dumps({"prog": self.prog, "rows": rows}) + "\n")
    return real(self, args, namespace)
argparse.ArgumentParser.parse_args = parse_args
sys.argv = [script, *sys.argv[3:]]
runpy.run_path(script, run_name="__main__")
"""


def _tree_state() -> str:
    """What git sees in the working tree (tracked changes and untracked files)."""
    return subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=ROOT, capture_output=True,
                          text=True).stdout  # fmt: skip


@pytest.mark.parametrize("script", SCRIPTS)
def test_script_answers_help_and_changes_nothing(tmp_path, script):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    wrapper, record = tmp_path / "record.py", tmp_path / "record.jsonl"
    wrapper.write_text(RECORD)
    before = _tree_state()
    proc = subprocess.run(
        [sys.executable, str(wrapper), str(record), os.path.join(ROOT, "scripts", script), "-h"],
        cwd=str(cwd),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.startswith("usage: "), proc.stdout[:300]
    assert os.listdir(cwd) == [], f"{script} -h created {os.listdir(cwd)}"
    assert _tree_state() == before, f"{script} -h changed the checkout"
    parsers = [json.loads(line) for line in record.read_text().splitlines()]
    assert parsers, f"{script} -h printed help without argparse"
    for parser in parsers:
        for row in parser["rows"]:
            if row["suppressed"]:
                continue
            flag = max(row["flags"], key=len)
            assert row["help"], f"{script}: {flag} has no help text"
            if not row["plain"]:  # a default worth saying: said
                shown = "default" in row["help"] or f"({row['default']})" in row["help"]
                assert shown, f"{script}: {flag} does not show its default {row['default']}"
