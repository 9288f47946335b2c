"""Render a sweep (meshes x techniques x settings x rigs x cameras x sizes) on a Dask cluster.

    .venv/bin/python scripts/sweep.py SPEC.yaml [--workers N] [--scheduler ADDRESS]
    .venv/bin/python scripts/sweep.py --report SPEC.yaml|OUT_DIR

Without ``--scheduler`` a LocalCluster of N process workers runs it (default: one per core).
Each item writes its image, sidecar (and NPZ passes with ``passes: true``) under
``OUT/items/<item>/`` and one row; ``OUT/results.csv`` (and ``results.parquet``, typed) is the
table.  Started again, a sweep skips what is done and renders again what failed for the
machinery's sake (a dead worker, a lost scheduler).  Ctrl-C stops it cleanly (the table written,
exit 130); exit 1 when some rows hold an error.  ``--report`` writes ``OUT/report.md`` with
matplotlib plots (PNG and SVG).  See docs/sweeps.md.
"""

import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)


def main(argv=None) -> int:
    from shadow_addon.sweep.cli import main as sweep_main

    return sweep_main(argv)


if __name__ == "__main__":  # spawned Dask workers import this file as __mp_main__: keep it inert
    sys.exit(main(sys.argv[1:]))
