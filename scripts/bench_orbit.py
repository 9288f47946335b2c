"""Orbit benchmark of the real window (issue 24): the redraw interval of each shading setup, one window, one run.

The demo scene (startup cube removed) in Blender 4.3 of the Debian 13 root (``scripts/gui_env.sh``), the add-on
installed from the ``make extension`` zip; the view turns 2 degrees per redraw, ``BENCH_STEPS`` (16) redraws per
setup after a warm-up (EEVEE compiles its shaders), the setups taking turns for ``BENCH_ROUNDS`` (5) rounds (each
round starting one setup later), and a
``POST_PIXEL`` draw handler records ``perf_counter`` at each redraw.  Prints the median interval of each setup (all
its redraws), where the toolkit's share of a redraw goes (scene sync, renderer, blit) and the ratios issue 24 sets
targets for, over all redraws and within each round:
the overlay <= 1.15x Solid; the toolkit's Rendered shading >= 3x faster than EEVEE's and no slower than Solid;
and issue 23's: Rendered with shadow maps, the camera moving only, <= 1.2x the bare render of the same views
(technique None: Lambert and ambient, no shadow pass).
Not a test: on llvmpipe the figures move with the machine's load.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
GUI = os.path.join(os.path.dirname(HERE), "tests", "gui")
sys.path.insert(0, GUI)
sys.path.insert(0, os.path.dirname(HERE))

import harness  # noqa: E402

from shadow_addon.output.files import write_json  # noqa: E402
from shadow_addon.reference.bench.scale import ORBIT_JSON  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description="Time an orbit of the demo scene in a real Blender 4.3 window, each shading setup in turn "
        "(needs the Debian 13 root that scripts/gui_env.sh makes).",
    )
    parser.add_argument("--json", action="store_true", help="also print every setup's figures as one JSON line")
    parser.add_argument(
        "--no-save",
        action="store_true",
        help="do not write bench/orbit.json (the figures the benchmarks page and the scale targets show)",
    )
    args = parser.parse_args(argv)
    ready, root, line = harness.env_status()
    if not ready:
        print(f"bench_orbit: {line} (run scripts/gui_env.sh)", file=sys.stderr)
        return 1
    zip_path = harness.build_zip(tempfile.mkdtemp(prefix="bench-orbit-zip-"))
    run = harness.run_blender(root, zip_path, os.path.join(GUI, "scn_bench_orbit.py"), "bench-orbit", timeout=1500)
    if run.rc != 0 or run.result.get("errors") or "orbit" not in run.records:
        print(f"bench_orbit: the Blender run failed (exit {run.rc}):", file=sys.stderr)
        print("\n".join(run.result.get("errors", [])) or run.log[-3000:], file=sys.stderr)
        return 1
    orbit = run.records["orbit"]
    print(f"Orbit, 2 degrees per redraw, median redraw interval ({harness.SCREEN[0]}x{harness.SCREEN[1]} window):")
    for label, r in orbit.items():
        print(f"  {label:34s} {r['median_ms']:7.0f} ms  (min {r['min_ms']:.0f}, max {r['max_ms']:.0f}, n {r['n']})")
    region = run.records.get("region")
    print(f"The toolkit's share, median ms per redraw (3D view region {region[0]}x{region[1]}):" if region else "")
    for label, r in orbit.items():
        if "toolkit_ms" in r:
            parts = ", ".join(f"{k} {v:.1f}" for k, v in r["toolkit_ms"].items())
            frames = ", ".join(f"{k} {v}" for k, v in r.get("frames", {}).items() if v)
            print(f"  {label:34s} {parts}  ({frames})")
    names = {
        "overlay": "Shadows over Blender (overlay)",
        "ours": "Rendered: Shadow Toolkit",
        "eevee": "Rendered: EEVEE",
        "solid": "Solid",
        "sm": "Rendered: Shadow Toolkit, shadow maps",
        "bare": "Rendered: Shadow Toolkit, bare (no shadows)",
    }
    m = {k: orbit[v]["median_ms"] for k, v in names.items() if v in orbit}  # (BENCH_SKIP leaves setups out)
    per_round = {k: orbit[v].get("round_medians_ms", [m[k]]) for k, v in names.items() if v in orbit}

    def ratio(a: str, b: str) -> str:
        if a not in m or b not in m:
            return "not measured (BENCH_SKIP)"
        rounds = sorted(x / y for x, y in zip(per_round[a], per_round[b]))
        within = f"; per round {', '.join(f'{x:.2f}' for x in rounds)}" if len(rounds) > 1 else ""
        return f"{m[a] / m[b]:.2f}x (medians of all redraws{within})"

    targets = {  # name: (a, b, label, limit, higher is better)
        "overlay": ("overlay", "solid", "Shadows over Blender / Solid (issue 24)", 1.15, False),
        "eevee": ("eevee", "ours", "EEVEE Rendered / the toolkit's Rendered (issue 24)", 3.0, True),
        "solid": ("ours", "solid", "the toolkit's Rendered / Solid (issue 24)", 1.0, False),
        "camera_only": ("sm", "bare", "Rendered, shadow maps / bare: camera-only redraws (issue 23)", 1.2, False),
    }
    for a, b, label, limit, higher in targets.values():
        print(f"{label}: {ratio(a, b)} (target {'>=' if higher else '<='} {limit:g})")
    if args.json:
        print(json.dumps(orbit))
    if not args.no_save:
        ratios = {
            name: {
                "label": label,
                "measured": m[a] / m[b],
                "rounds": [x / y for x, y in zip(per_round[a], per_round[b])],
                "limit": limit,
                "higher_is_better": higher,
            }
            for name, (a, b, label, limit, higher) in targets.items()
            if a in m and b in m
        }
        saved = {
            "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
            "blender": run.records.get("blender", "4.3"),
            "window": f"{harness.SCREEN[0]}x{harness.SCREEN[1]}",
            "region": f"{region[0]}x{region[1]}" if region else None,
            "setups": orbit,
            "ratios": ratios,
        }
        write_json(ORBIT_JSON, saved)
        print(f"wrote {ORBIT_JSON} (scripts/bench.py --from-json bench/results.json puts it on the benchmarks page)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
