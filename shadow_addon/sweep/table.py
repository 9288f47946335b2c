"""The results table: one row per item, assembled from the items' ``row.json`` files.

Written as ``results.csv`` (standard library only, atomically; ``pandas.read_csv`` reads it too).
Dict, list and flag cells (``settings``, ``timings``, ``warnings``, ``mesh_loaded``) are JSON text;
:func:`read` gives the rows back with numbers as numbers.
"""

from __future__ import annotations

import csv
import json
import math
import os

COLUMNS = [
    "item",
    "mesh",
    "mesh_name",
    "technique",
    "settings",
    "settings_label",
    "rig",
    "camera",
    "width",
    "height",
    "triangles",
    "lights",
    "mesh_loaded",
    "frame_ms",
    "wall_s",
    "timings",
    "mismatch",
    "interior_mismatch",
    "shadow_pixels",
    "ao_mae",
    "ao_correlation",
    "ao_pixels",
    "fidelity_s",
    "image",
    "worker",
    "render_pid",
    "warnings",
    "finished_at",
    "error",
]
NUMERIC = {
    "width",
    "height",
    "triangles",
    "lights",
    "frame_ms",
    "wall_s",
    "mismatch",
    "interior_mismatch",
    "shadow_pixels",
    "ao_mae",
    "ao_correlation",
    "ao_pixels",
    "fidelity_s",
    "render_pid",
}
JSON_CELLS = {"settings", "timings", "warnings", "mesh_loaded"}
CSV_NAME = "results.csv"


def _cell(name: str, value):
    if value is None:
        return ""
    if name in JSON_CELLS:
        return json.dumps(value, sort_keys=True)
    if isinstance(value, float) and not math.isfinite(value):
        return ""
    return value


def write(out_dir: str, rows: list[dict]) -> list[str]:
    """Write the table(s) into ``out_dir``; return the paths written."""
    from ..output.files import atomic_path

    path = os.path.join(out_dir, CSV_NAME)
    with atomic_path(path, ".csv") as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
            w.writeheader()
            for r in rows:
                w.writerow({c: _cell(c, r.get(c)) for c in COLUMNS})
    return [path]


def read(path: str) -> list[dict]:
    """Rows of a ``results.csv`` (or of the folder holding one): numbers as floats, JSON cells parsed."""
    if os.path.isdir(path):
        path = os.path.join(path, CSV_NAME)
    rows = []
    with open(path, newline="", encoding="utf-8") as fh:
        for raw in csv.DictReader(fh):
            row = {}
            for k, v in raw.items():
                if v == "" or v is None:
                    row[k] = None
                elif k in NUMERIC:
                    row[k] = float(v)
                elif k in JSON_CELLS:
                    row[k] = json.loads(v)
                else:
                    row[k] = v
            rows.append(row)
    return rows
