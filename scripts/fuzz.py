"""Fuzz the OBJ reader and the command line with seeded, mutated real meshes and hostile files.

    .venv/bin/python scripts/fuzz.py [--count 1000] [--seed 14] [--batch 250] [--time-limit 120] [--large]
                                     [--keep DIR]

Every case must render or be refused by exactly one line naming the file: never a traceback,
a signal, another exit code or a half-written output, and a multi-file run renders the good
files next to the bad ones.  Cases run in child processes of ``--batch`` cases each, so a crash
(a signal) is caught and reported with the case that was running.  Each case has ``--time-limit``
seconds (a case past it is an anomaly, and the next case runs); a child that stops answering
altogether (a hang in native code, where the per-case alarm cannot reach) is killed after its
batch's share of time and reported with the case it was on.  ``--large`` makes the generated
holes and grids huge.  Prints the counts and every anomaly; exits 1 if there was one.  The work
is in :mod:`shadow_addon.reference.fuzz`.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)


def worker(seed: int, count: int, start: int, stop: int, work: str, time_limit: float, large: bool) -> int:
    from shadow_addon.reference import fuzz

    meshes = fuzz.base_meshes(os.path.join(ROOT, "assets"))
    chosen = [c for i, c in enumerate(fuzz.cases(seed, count, meshes, large=large)) if start <= i < stop]
    log = lambda line: print("CASE " + line, flush=True)  # noqa: E731
    summary = fuzz.run_cases(chosen, work, log=log, time_limit=time_limit)
    print("RESULT " + json.dumps({"counts": summary["counts"], "anomalies": summary["anomalies"]}), flush=True)
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="fuzz.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--count", type=int, default=1000, help="number of cases (default 1000)")
    p.add_argument("--seed", type=int, default=14, help="seed of the case generator (default 14)")
    p.add_argument("--batch", type=int, default=250, help="cases per child process (default 250)")
    p.add_argument(
        "--time-limit", type=float, default=120.0, metavar="S", help="seconds one case may take (default 120)"
    )
    p.add_argument("--large", action="store_true", help="huge generated holes and grids (default: moderate)")
    p.add_argument("--keep", metavar="DIR", help="keep the inputs and outputs in DIR")
    p.add_argument("--worker", nargs=3, type=int, metavar=("START", "STOP", "COUNT"), help=argparse.SUPPRESS)
    p.add_argument("--work", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        start, stop, count = args.worker
        return worker(args.seed, count, start, stop, args.work, args.time_limit, args.large)
    if args.time_limit <= 0:
        p.error(f"--time-limit must be positive, got {args.time_limit:g}")
    base = args.keep or tempfile.mkdtemp(prefix="shadow_fuzz_")
    totals = {"rendered": 0, "refused": 0, "crashed": 0, "timeout": 0, "skipped": 0}
    anomalies = []
    try:
        for start in range(0, args.count, args.batch):
            stop = min(args.count, start + args.batch)
            work = os.path.join(base, f"batch{start:05d}")
            cmd = [sys.executable, os.path.abspath(__file__), "--seed", str(args.seed)]
            cmd += ["--worker", str(start), str(stop), str(args.count), "--work", work]
            cmd += ["--time-limit", str(args.time_limit)] + (["--large"] if args.large else [])
            # each case has its limit, the multi-file run the sum of the "none" ones: twice that in all, and start-up
            batch_limit = 2 * args.time_limit * (stop - start) + 120
            try:
                proc = subprocess.run(cmd, capture_output=True, text=True, timeout=batch_limit)
            except subprocess.TimeoutExpired as exc:
                out = exc.stdout.decode() if isinstance(exc.stdout, bytes) else exc.stdout or ""
                last = [ln for ln in out.splitlines() if ln.startswith("CASE ")][-1:] or ["(before the first case)"]
                anomalies.append(
                    f"cases {start}..{stop - 1}: the child stopped answering ({batch_limit:g} s) after {last[0]}"
                )
                totals["timeout"] += 1
                continue
            lines = proc.stdout.splitlines()
            result = [ln for ln in lines if ln.startswith("RESULT ")]
            if proc.returncode != 0 or not result:
                last = [ln for ln in lines if ln.startswith("CASE ")][-1:] or ["(before the first case)"]
                anomalies.append(
                    f"cases {start}..{stop - 1}: the child ended with {proc.returncode} after {last[0]}; "
                    f"stderr: {proc.stderr.strip().splitlines()[-1:] or ''}"
                )
                continue
            data = json.loads(result[-1][len("RESULT ") :])
            for k, v in data["counts"].items():
                totals[k] += v
            anomalies += data["anomalies"]
            print(f"cases {start}..{stop - 1}: {data['counts']}", flush=True)
    finally:
        if not args.keep:
            shutil.rmtree(base, ignore_errors=True)
    print(
        f"fuzz: {args.count} cases (seed {args.seed}): {totals['rendered']} rendered, {totals['refused']} refused "
        f"with one line, {totals['timeout']} past the time limit, {totals['skipped']} skipped (not possible here), "
        f"{len(anomalies)} anomalies"
    )
    for a in anomalies:
        print("  ANOMALY " + a)
    return 1 if anomalies else 0


if __name__ == "__main__":
    sys.exit(main())
