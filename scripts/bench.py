"""Benchmark every technique against the bare render, Blender's engines and ground truth.

    .venv/bin/python scripts/bench.py [--quick] [--no-peers] [--quiet]
    .venv/bin/python scripts/bench.py --scale [--quick]

Writes ``bench/results.json`` (machine, renderer, Blender version, every figure) and
``docs/benchmarks.md`` (tables), and prints a short table last, with the targets that are
not met.  ``--quick`` is the CI smoke mode (a few minutes: small frame tables, the targets
with fewer frames); it writes beside them, ``bench/results.quick.json`` and
``docs/benchmarks.quick.md``, so the committed full results stay.  The full run records its
duration in both files.
``--scale`` measures only the scale section (issue 23: F12 through the installed add-on on 100 to 10,000
objects, 10,000 instances and 0.5M to 4M triangles, against Workbench and EEVEE in the same process; about
an hour on 2 loaded cores with llvmpipe, a minute with ``--quick``) and merges it into the results file, the
tables and the README's speed table; a full run measures it too unless ``--no-scale`` (a ``--quick`` run
leaves it out: ``--scale --quick`` is its smoke variant).
With tqdm installed and stdout a terminal, a progress bar counts the sections (``--quiet``: no bar and
no per-row lines, only what was written and the short table).
The work is in :mod:`shadow_addon.reference.bench`.
"""

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from shadow_addon.output import files  # noqa: E402
from shadow_addon.reference import bench  # noqa: E402


def output_paths(quick: bool, json_path=None, markdown_path=None) -> tuple[str, str]:
    """Where results go: the committed full results, or beside them for a quick run."""
    tail = ".quick" if quick else ""
    return (
        json_path or os.path.join(ROOT, "bench", f"results{tail}.json"),
        markdown_path or os.path.join(ROOT, "docs", f"benchmarks{tail}.md"),
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="bench.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="small plan for CI smoke runs (a few minutes)")
    p.add_argument("--no-peers", action="store_true", help="skip Workbench, EEVEE and Cycles")
    p.add_argument("--json", help="results file (default bench/results.json, with --quick bench/results.quick.json)")
    p.add_argument("--markdown", help="tables file (default docs/benchmarks.md, with --quick docs/benchmarks.quick.md)")
    p.add_argument("--from-json", metavar="FILE", help="only rewrite the tables from an earlier results file")
    p.add_argument(
        "--no-sweep", action="store_true", help="skip the sweep throughput section (on by default, not --quick)"
    )
    p.add_argument(
        "--sweep", action="store_true", help="only measure sweep throughput, merged into the results file and tables"
    )
    p.add_argument(
        "--scale",
        action="store_true",
        help="only measure the scale section (F12 on thousands of objects, instances, millions of triangles), "
        "merged into the results file and tables",
    )
    p.add_argument(
        "--scale-scene",
        action="append",
        metavar="NAME",
        help="with --scale: only this scene (repeatable, e.g. '10000 instances'), put into the results file's "
        "scale section in place of its earlier figures",
    )
    p.add_argument("--no-scale", action="store_true", help="skip the scale section of a full run (not in --quick)")
    p.add_argument(
        "--no-persistent-data",
        action="store_true",
        help="scale section: F12 with Blender's Persistent Data off (on by default: Blender then keeps the "
        "toolkit's engine and render depsgraph between renders; Workbench and EEVEE are refused it either way)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar and no per-row lines")
    args = p.parse_args(argv)
    args.json, args.markdown = output_paths(args.quick, args.json, args.markdown)
    if args.sweep:
        return sweep_only(args)
    if args.scale or args.scale_scene:
        return scale_only(args)
    if args.from_json:
        import json

        try:
            with open(args.from_json, encoding="utf-8") as fh:
                results = json.load(fh)
        except (OSError, ValueError) as exc:
            print(f"bench.py: error: {args.from_json}: cannot read results ({exc})", file=sys.stderr)
            return 2
        wrote = args.markdown
        if results.get("scale"):  # the real window's orbit figures as scripts/bench_orbit.py saved them last
            from shadow_addon.reference.bench import scale

            results["scale"] = scale.attach_orbit(results["scale"])
            if os.path.abspath(args.from_json) == os.path.abspath(args.json):
                files.write_json(args.json, results)
                wrote = f"{args.json} and {wrote}"
    else:
        from shadow_addon.output.progress import Progress

        partial = args.json + ".partial"
        with Progress(desc="bench", quiet=args.quiet, unit="section") as bar:
            results = bench.run(
                args.quick,
                log=bar.write,
                peers=not args.no_peers,
                checkpoint=lambda r: files.write_json(partial, r),
                sweep=None if args.no_sweep or args.quick else measure_sweep,
                progress=bar,
                scale=not (args.no_scale or args.quick),
            )
        if os.path.exists(partial):
            os.unlink(partial)
        files.write_json(args.json, results)
        wrote = f"{args.json} and {args.markdown}"
    with files.atomic_path(args.markdown) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(bench.markdown(results))
    if not results["quick"] and results.get("target_peers") and args.json == output_paths(False)[0]:
        write_readme_table(results)
        wrote += " and README.md's speed table"
    print(f"wrote {wrote} (benchmark took {results['duration_s']:.0f} s)")
    print(bench.short_table(results))
    if results.get("scale"):
        print(bench.scale_short(results["scale"]))
    return 0


def scale_only(args) -> int:
    """``--scale``: measure the scale section alone and merge it into an earlier results file (a full run's:
    its tables and, for the committed results, the README's speed table are rewritten), or write it on its own."""
    import json

    try:
        with open(args.json, encoding="utf-8") as fh:
            results = json.load(fh)
    except (OSError, ValueError):
        results = None
    if not isinstance(results, dict) or "frames" not in results:  # not a full run's file: the section on its own
        results = {"quick": args.quick}
    from shadow_addon.reference.bench import scale

    partial = args.json + ".partial"
    old = results.get("scale") if args.scale_scene else None

    def keep(sc):
        files.write_json(partial, dict(results, scale=scale.merged(old, sc) if old else sc))

    try:
        section = bench.measure_scale(
            args.quick,
            log=print,
            checkpoint=keep,
            only=args.scale_scene,
            persistent_data=not args.no_persistent_data,
        )
    except ValueError as exc:  # an unknown --scale-scene
        print(f"bench.py: error: --scale-scene: {exc}", file=sys.stderr)
        return 2
    if os.path.exists(partial):
        os.unlink(partial)
    results["scale"] = section = scale.attach_orbit(scale.merged(old, section) if old else section)
    results.setdefault("machine", section["machine"])
    files.write_json(args.json, results)
    with files.atomic_path(args.markdown) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(bench.markdown(results))
    wrote = f"{args.json} and {args.markdown}"
    if "frames" in results and not results["quick"] and results.get("target_peers"):
        if args.json == output_paths(False)[0]:
            write_readme_table(results)
            wrote += " and README.md's speed table"
    print(f"wrote {wrote} (scale section: this run {section.get('last_run_s', section['duration_s']):.0f} s)")
    print(bench.scale_short(section))
    return 0


def write_readme_table(results: dict) -> None:
    """Replace README.md's speed table (between its two marker comments) with this run's."""
    path = os.path.join(ROOT, "README.md")
    with open(path, encoding="utf-8") as fh:
        text = bench.with_speed_table(fh.read(), results)
    with files.atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)


def measure_sweep(log) -> dict:
    """Throughput of a 40-item sweep on 1 and 2 workers against sequential render.py (items per second)."""
    from shadow_addon.sweep import bench as sweep_bench

    return sweep_bench.measure(log=log)


def sweep_only(args) -> int:
    """``--sweep``: measure the sweep section alone and merge it into an earlier full results file."""
    import json
    import time

    try:
        with open(args.json, encoding="utf-8") as fh:
            results = json.load(fh)
    except (OSError, ValueError):
        results = None
    if not isinstance(results, dict) or "frames" not in results:  # not a full run's file: nothing to merge into
        results = None
    start = time.perf_counter()
    section = measure_sweep(print)
    if results is None:  # nothing to merge into: the section on its own
        from shadow_addon.core.gpu_context import ensure_gpu

        ensure_gpu()  # bench.machine() names the GPU renderer
        files.write_json(args.json, {"machine": bench.machine(), "sweep": section})
        print(f"wrote {args.json} (sweep section only, {time.perf_counter() - start:.0f} s)")
        return 0
    results["sweep"] = section
    results["sweep"]["date"] = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    files.write_json(args.json, results)
    with files.atomic_path(args.markdown) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(bench.markdown(results))
    print(f"wrote {args.json} and {args.markdown} (sweep section, {time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else None))
