"""Sweep throughput for ``scripts/bench.py``: a 40-item sweep on 1 and 2 workers against plain render.py.

The same 40 items (4 meshes x [shadow-map 4 settings, shadow-volume 2, ssao 4], 320x240, the
default rig, one frame each, PNG + sidecar, no fidelity) are rendered three ways in one run:

- *sequential*: ``scripts/render.py`` as a user would run it in a shell loop, one call per
  technique and setting with all four meshes (10 calls: each pays its own start-up);
- *sweep, 1 worker* and *sweep, 2 workers*: ``shadow_addon.sweep.runner.run`` on a fresh
  LocalCluster, from scratch (cluster start-up included in the total; ``render_s`` is the time
  from the first submitted item to the last finished one).

Items per second are reported for each, and as a ratio to the sequential run.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time

from .spec import from_dict, plan, settings_grid

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHARED_ASSETS = os.path.normpath(os.path.join(ROOT, "..", "shared", "assets"))
MESHES = ["dodecahedron", "suzanne", "spot", "teapot"]
VARIED = {
    "shadow-map": {"size": [1024, 2048], "filter": ["pcf", "pcss"]},
    "shadow-volume": {"casters": ["both", "auto"]},
    "ssao": {"samples": [16, 32], "half_res": [False, True]},
}
"""The settings each technique's items vary; every technique of the registry is swept, one without an entry here
at its defaults."""


def spec_dict(out: str, size=(320, 240)) -> dict:
    from ..render import registry

    meshes = []
    for name in MESHES:
        path = os.path.join(SHARED_ASSETS, name + ".obj")
        if not os.path.exists(path):
            path = os.path.join(ROOT, "assets", name + ".obj")
        meshes.append(path)
    return {
        "out": out,
        "meshes": meshes,
        "techniques": list(registry.REGISTRY),
        "sizes": [f"{size[0]}x{size[1]}"],
        "lights": ["default"],
        "settings": {name: grid for name, grid in VARIED.items() if name in registry.REGISTRY},
        "fidelity": False,
        "frames": 1,
        "warmup": 0,
    }


def render_py_args(technique: tuple[str, ...], point: dict) -> list[str]:
    """The render.py options of one settings point (flags found in the CLI's own parser)."""
    from ..cli import build_parser
    from ..render import registry

    actions = {a.dest: a for a in build_parser()._actions}
    args = ["--technique", registry.technique_label(technique)]
    for name, settings in point.items():
        dest_of = {setting: dest for dest, setting in registry.REGISTRY[name].cli_names.items()}
        for key, value in settings.items():
            action = actions[dest_of[key]]
            flag = action.option_strings[-1]
            if action.nargs == 0:  # store_true / store_const: given or not
                if value:
                    args.append(flag)
            else:
                args += [flag, str(value)]
    return args


def measure(log=print, size=(320, 240), workers=(1, 2)) -> dict:
    from . import runner

    tmp = tempfile.mkdtemp(prefix="sweep-bench-")
    try:
        spec = from_dict(spec_dict(os.path.join(tmp, "seq"), size))
        items = plan(spec)
        result = {"items": len(items), "width": size[0], "height": size[1], "meshes": MESHES, "runs": []}
        result["load_average_before"] = list(os.getloadavg())  # these machines are shared: say how busy

        calls = [(names, point) for names in spec.techniques for point in settings_grid(spec, names)]
        start = time.perf_counter()
        for i, (names, point) in enumerate(calls):  # one folder per call: render.py names files by technique
            cmd = [sys.executable, os.path.join(ROOT, "scripts", "render.py"), "-o", *spec.meshes]
            out = os.path.join(spec.out, f"call{i}")
            cmd += ["--size", f"{size[0]}x{size[1]}", "--out", out, "--quiet", *render_py_args(names, point)]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                raise RuntimeError(f"render.py failed ({proc.returncode}): {proc.stderr.strip()[-500:]}")
        seconds = time.perf_counter() - start
        written = sum(f.endswith(".png") for _, _, fs in os.walk(spec.out) for f in fs)
        seq = {"how": "sequential render.py", "calls": len(calls), "seconds": seconds, "items_per_s": written / seconds}
        result["runs"].append(seq)
        log(
            f"  sequential render.py   {len(calls)} calls, {written} images  {seconds:6.1f} s  "
            f"{seq['items_per_s']:.2f}/s"
        )
        if written != len(items):
            raise RuntimeError(f"render.py wrote {written} images for {len(items)} items")

        for n in workers:
            spec_n = from_dict(spec_dict(os.path.join(tmp, f"w{n}"), size))
            start = time.perf_counter()
            summary = runner.run(spec_n, workers=n, progress=False, log=lambda *a: None)
            seconds = time.perf_counter() - start
            if summary["rendered"] != len(items) or summary["errors"]:
                raise RuntimeError(f"sweep on {n} worker(s): {summary}")
            run = {
                "how": f"sweep, {n} worker{'s' if n > 1 else ''}",
                "workers": summary["workers"],
                "seconds": seconds,
                "cluster_s": summary.get("cluster_s"),
                "render_s": summary.get("render_s"),
                "items_per_s": len(items) / seconds,
                "render_items_per_s": len(items) / summary["render_s"] if summary.get("render_s") else None,
            }
            result["runs"].append(run)
            log(
                f"  sweep, {n} worker(s)     {seconds:6.1f} s (cluster {run['cluster_s']:.1f} s)  "
                f"{run['items_per_s']:.2f}/s, {run['render_items_per_s']:.2f}/s once started"
            )
        result["load_average_after"] = list(os.getloadavg())
        base = seq["items_per_s"]
        for run in result["runs"]:
            run["ratio_to_sequential"] = run["items_per_s"] / base
        return result
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
