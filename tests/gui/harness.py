"""Host side of the real-window tier: one Blender 4.3 process with its own X display and user folder.

:func:`run_blender` runs, inside the Debian 13 root of ``scripts/gui_env.sh``, a fresh ``Xvfb`` (a free display
picked by ``-displayfd``) and ``blender --factory-startup --enable-event-simulate`` with :mod:`driver` and a
scenario file; each run has its own folder under the root's ``/tmp`` (the add-on zip, the user folder that
``BLENDER_USER_RESOURCES`` names, screenshots and ``result.json``), which the host reads back.  Also used by
``scripts/bench_orbit.py``.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
ENV_SCRIPT = os.path.join(REPO, "scripts", "gui_env.sh")
SCREEN = (1024, 640)
"""The Xvfb screen and Blender window size: small, since llvmpipe shares the machine's few cores."""

RUN_SH = r"""#!/bin/sh
# inside the root: a private X server on a free display, Blender in it, the X server stopped after
set -u
DIR=$1; W=$2; H=$3; shift 3
Xvfb -displayfd 3 -screen 0 "${W}x${H}x24" -nolisten tcp -noreset 3>"$DIR/display" >"$DIR/xvfb.log" 2>&1 &
XPID=$!
i=0
while [ ! -s "$DIR/display" ]; do
  i=$((i+1)); [ $i -gt 300 ] && { echo "gui: Xvfb did not start (see xvfb.log)" >&2; kill $XPID; exit 97; }
  sleep 0.1
done
export DISPLAY=":$(cat "$DIR/display")"
export HOME="$DIR/home" BLENDER_USER_RESOURCES="$DIR/user" GUI_OUT="$DIR/out"
"$@"
rc=$?
kill $XPID 2>/dev/null; wait $XPID 2>/dev/null
exit $rc
"""


def env_status() -> tuple[bool, str, str]:
    """``(ready, root, line)`` from ``scripts/gui_env.sh --check`` (never builds)."""
    try:
        proc = subprocess.run(["bash", ENV_SCRIPT, "--check"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return False, "", f"gui_env: unavailable: {exc}"
    line = (proc.stdout.strip().splitlines() or ["gui_env: unavailable: no answer from scripts/gui_env.sh"])[-1]
    ready = proc.returncode == 0 and line.startswith("gui_env: ready ")
    return ready, line.removeprefix("gui_env: ready ").strip() if ready else "", line


def build_zip(out_dir: str) -> str:
    """The extension zip ``make extension`` builds (scripts/build_extension.py, run with the project's .venv)."""
    py = os.path.join(REPO, ".venv", "bin", "python")
    proc = subprocess.run(
        [py if os.path.exists(py) else sys.executable, os.path.join(REPO, "scripts", "build_extension.py"), out_dir],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    return proc.stdout.strip().splitlines()[-1]


@dataclass
class Run:
    """One finished Blender process: exit code, output, its result.json and where its screenshots are."""

    rc: int
    out: str
    log: str
    result: dict = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def records(self) -> dict:
        return self.result.get("records", {})

    def shot(self, name: str) -> tuple[np.ndarray, dict]:
        """Screenshot ``name`` as uint8 (H, W, 3), row 0 at the top, and its metadata."""
        from shadow_addon.output.files import read_png

        img = read_png(os.path.join(self.out, f"{name}.png"))[..., :3]
        return img, self.result["shots"][name]

    def assert_clean(self) -> None:
        """Exit 0, the scenario finished, no exception in the driver, no Python traceback or overlay error printed."""
        tail = self.log[-6000:]
        assert not self.result.get("errors"), "\n".join(self.result.get("errors", [])) + "\n--- log:\n" + tail
        assert self.result.get("finished"), f"the scenario did not finish (rc {self.rc})\n--- log:\n{tail}"
        assert self.rc == 0, f"Blender exited with {self.rc}\n--- log:\n{tail}"
        assert "Traceback" not in self.log, tail
        assert "Shadow Toolkit overlay:" not in self.log, tail


def run_blender(
    root: str,
    zip_path: str,
    scenario: str,
    label: str,
    blend: str | None = None,
    timeout: float = 300.0,
    keep: str | None = None,
    size: tuple[int, int] = SCREEN,
) -> Run:
    """Run ``scenario`` (a file of this folder, or a path) in a fresh Blender window; returns its :class:`Run`.

    ``keep``: a host folder the run's output folder is copied to (screenshots for the README, failures).
    """
    base = os.path.join(root, "tmp", "shadow-gui")
    os.makedirs(base, exist_ok=True)
    host_dir = tempfile.mkdtemp(prefix=f"{label}-", dir=base)
    inner = "/" + os.path.relpath(host_dir, root)
    for sub in ("out", "user", "home"):
        os.makedirs(os.path.join(host_dir, sub))
    for name in ("driver.py",):
        shutil.copy(os.path.join(HERE, name), host_dir)
    scen = scenario if os.path.isabs(scenario) else os.path.join(HERE, scenario)
    shutil.copy(scen, os.path.join(host_dir, "scenario.py"))
    shutil.copy(zip_path, os.path.join(host_dir, "addon.zip"))
    with open(os.path.join(host_dir, "run.sh"), "w") as f:
        f.write(RUN_SH)
    args = [
        "bash",
        ENV_SCRIPT,
        "run",
        "/bin/sh",
        f"{inner}/run.sh",
        inner,
        str(size[0]),
        str(size[1]),
        "/usr/bin/env",
        f"GUI_ZIP={inner}/addon.zip",
        f"GUI_SCENARIO={inner}/scenario.py",
        f"GUI_SCREEN={size[0]}x{size[1]}",
        # the orbit bench's knobs (BENCH_STEPS, BENCH_ROUNDS, BENCH_SKIP): the root's env -i would drop them
        *sorted(f"{k}={v}" for k, v in os.environ.items() if k.startswith("BENCH_")),
        "blender",
        "--factory-startup",
        "--enable-event-simulate",
        "-noaudio",
        "--window-geometry",
        "0",
        "0",
        str(size[0]),
        str(size[1]),
    ]
    if blend:
        args.append(blend)
    args += ["--python-exit-code", "1", "--python", f"{inner}/driver.py"]
    t0 = time.monotonic()
    # a session of its own, so a run past the timeout is stopped whole (chroot, Xvfb and Blender)
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        log, _ = proc.communicate(timeout=timeout)
        rc = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        log, _ = proc.communicate()
        rc = 124
        log += f"\ngui: Blender ran past {timeout:.0f} s and was stopped"
    seconds = time.monotonic() - t0
    out = os.path.join(host_dir, "out")
    result_path = os.path.join(out, "result.json")
    result = json.load(open(result_path)) if os.path.exists(result_path) else {}
    with open(os.path.join(host_dir, "blender.log"), "w") as f:
        f.write(log)
    if keep:
        shutil.rmtree(keep, ignore_errors=True)
        shutil.copytree(out, keep)
        shutil.copy(os.path.join(host_dir, "blender.log"), keep)
    return Run(rc, out, log, result, seconds)
