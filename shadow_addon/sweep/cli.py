"""``scripts/sweep.py``: run a sweep file, or ``--report`` on its results.

Exit codes: 0 every item done without error; 1 some rows hold an error (the count and the first
few items are named on stderr); 2 a bad sweep file, option or cluster (one line); 130 interrupted
(Ctrl-C: the table holds what was done, a rerun renders the rest).
"""

from __future__ import annotations

import argparse
import os
import sys

PROG = "sweep.py"
EXIT_ITEM_ERRORS = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
NAMED_ERRORS = 3  # error items named on the last line


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Render meshes x techniques x settings on a Dask cluster (a local one by default).",
        epilog="Relative paths in a sweep file are relative to the file's folder. Exit codes: 0 all items done, "
        "1 some rows hold an error, 2 bad input, 130 interrupted. See docs/sweeps.md.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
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
        summary = runner.run(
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
    except KeyboardInterrupt:  # before the items were submitted (the cluster starting)
        print(f"{PROG}: interrupted before any item rendered; run again to start", file=sys.stderr)
        return EXIT_INTERRUPTED
    if summary["interrupted"]:
        print(
            f"{PROG}: interrupted: {summary['done']} of {summary['items']} items done, table written; "
            "run again to render the rest",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    if summary["errors_total"]:
        named = "; ".join(summary["error_items"][:NAMED_ERRORS])
        more = f"; and {summary['errors_total'] - NAMED_ERRORS} more" if summary["errors_total"] > NAMED_ERRORS else ""
        print(
            f"{PROG}: {summary['errors_total']} of {summary['items']} items hold an error: {named}{more}",
            file=sys.stderr,
        )
        return EXIT_ITEM_ERRORS
    return 0
