"""``scripts/sweep.py``: run a sweep file, or ``--report`` on its results.  One-line errors, exit 2."""

from __future__ import annotations

import argparse
import os
import sys

PROG = "sweep.py"
EXIT_BAD_INPUT = 2


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Render meshes x techniques x settings on a Dask cluster (a local one by default).",
        epilog="Relative paths in a sweep file are relative to the file's folder. See docs/sweeps.md.",
    )
    p.add_argument("spec", metavar="SPEC", help="sweep file (.yaml/.yml/.json); with --report also an output folder")
    p.add_argument(
        "--workers", type=int, metavar="N", help="local worker processes (default: one per core, at most one per item)"
    )
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster (e.g. tcp://host:8786)")
    p.add_argument("--out", metavar="DIR", help="output folder (overrides the file's 'out')")
    p.add_argument("--retry-errors", action="store_true", help="render again the items whose row holds an error")
    p.add_argument("--report", action="store_true", help="only write OUT/report.md (with plots) from the table")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    log = (lambda *a, **k: None) if args.quiet else print

    def fail(msg: str) -> int:
        print(f"{PROG}: error: {msg}", file=sys.stderr)
        return EXIT_BAD_INPUT

    if args.workers is not None and args.workers < 1:
        return fail(f"--workers must be >= 1, got {args.workers}")
    from .spec import SpecError, load

    if args.report:
        from . import report

        if os.path.isdir(args.spec) and args.out is None:
            out = args.spec
        else:
            try:
                out = load(args.spec, out=args.out).out
            except SpecError as exc:
                return fail(str(exc))
        try:
            path = report.write(out)
        except report.ReportError as exc:
            return fail(str(exc))
        log(f"wrote {path}")
        return 0
    try:
        spec = load(args.spec, out=args.out)
    except SpecError as exc:
        return fail(str(exc))
    from . import runner

    try:
        runner.run(
            spec,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=not (args.no_progress or args.quiet),
            retry_errors=args.retry_errors,
            log=log,
        )
    except runner.SweepError as exc:
        return fail(str(exc))
    except OSError as exc:
        where = exc.filename or spec.out
        return fail(f"{where}: {exc.strerror or exc}")
    return 0
