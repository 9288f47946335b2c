"""The real-window tier (``make test-gui``): fixtures, and the rule that this folder runs only when asked for.

``make test`` collects ``tests/`` and must not start Blender windows: files here are collected only when
``SHADOW_GUI_TIER=1`` (set by ``make test-gui``) or when the command line names this folder or a file in it.
Without the Debian 13 root of ``scripts/gui_env.sh`` the tests skip with the script's one-line reason, except in
CI (``CI=true``), where the tier must really run: a missing root, or a skip of any kind, is a failure there.
"""

from __future__ import annotations

import os
import shutil
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

import harness  # noqa: E402

IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")


def _asked_for(config) -> bool:
    if os.environ.get("SHADOW_GUI_TIER") == "1":
        return True
    for arg in config.args:
        path = os.path.abspath(str(arg).split("::")[0])
        if path == HERE or path.startswith(HERE + os.sep):
            return True
    return False


def pytest_ignore_collect(collection_path, config):
    path = str(collection_path)
    if (path == HERE or path.startswith(HERE + os.sep)) and not _asked_for(config):
        return True
    return None


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """In CI a skipped real-window test is a failed one: the tier must run there."""
    outcome = yield
    report = outcome.get_result()
    if IN_CI and report.skipped and str(item.path).startswith(HERE):
        report.outcome = "failed"
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else report.longrepr
        report.longrepr = f"CI=true: the real-window tier must run, but it was skipped: {reason}"


@pytest.fixture(scope="session")
def gui_root() -> str:
    """The Debian 13 root (scripts/gui_env.sh made it); skips with the script's reason when it is not there."""
    ready, root, line = harness.env_status()
    if not ready:
        if IN_CI:
            pytest.fail(f"CI=true and the real-window environment is missing: {line}")
        pytest.skip(line)
    base = os.path.join(root, "tmp", "shadow-gui")
    shutil.rmtree(base, ignore_errors=True)  # runs of earlier sessions
    return root


@pytest.fixture(scope="session")
def addon_zip(gui_root, tmp_path_factory) -> str:
    """The extension zip as ``make extension`` builds it (scripts/build_extension.py)."""
    return harness.build_zip(str(tmp_path_factory.mktemp("zip")))


@pytest.fixture(scope="session")
def blender(gui_root, addon_zip):
    """``blender(scenario_file, label)`` -> :class:`harness.Run`: one fresh Blender window per call."""
    runs = []

    def run(scenario: str, label: str, **kw) -> harness.Run:
        r = harness.run_blender(gui_root, addon_zip, scenario, label, **kw)
        runs.append((label, r.seconds))  # screenshots, result.json and blender.log stay until the next session
        print(f"\n{label}: Blender ran {r.seconds:.1f} s (exit {r.rc}); output in {r.out}")
        return r

    yield run
