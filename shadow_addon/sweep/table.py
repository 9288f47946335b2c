"""The results table: one row per item, assembled from the items' ``row.json`` files.

Written as ``results.csv`` (standard library only, atomically; ``pandas.read_csv`` reads it too)
and, where pyarrow is installed (the project's environment has it), as ``results.parquet`` beside
it with typed columns: integers (``width``, ``height``, ``triangles``, ``lights``, ``ao_pixels``,
``shadow_pixels``, ``render_pid``), float64 figures and times, a boolean ``mesh_loaded``, strings
for the rest, and the dict and list cells (``settings``, ``timings``, ``warnings``) as JSON text.
In the CSV, dict, list and flag cells are JSON text; :func:`read` gives the rows back with numbers
as numbers.
"""

from __future__ import annotations

import csv
import json
import math
import os

COLUMN_KINDS = {
    "item": "str",
    "mesh": "str",
    "mesh_name": "str",
    "technique": "str",
    "settings": "json",
    "settings_label": "str",
    "rig": "str",
    "camera": "str",
    "width": "int",
    "height": "int",
    "triangles": "int",
    "lights": "int",
    "mesh_loaded": "flag",
    "frame_ms": "float",
    "wall_s": "float",
    "timings": "json",
    "mismatch": "float",
    "interior_mismatch": "float",
    "shadow_pixels": "int",
    "ao_mae": "float",
    "ao_correlation": "float",
    "ao_pixels": "int",
    "fidelity_s": "float",
    "image": "str",
    "worker": "str",
    "render_pid": "int",
    "warnings": "json",
    "finished_at": "str",
    "error": "str",
    "error_kind": "str",
}
"""Every column of the table, in order, with its kind: ``int`` and ``float`` numbers, ``str`` text, ``json``
(a dict or list cell, JSON text in both files) and ``flag`` (a boolean: JSON text in the CSV, a boolean column
in the parquet file)."""
COLUMNS = list(COLUMN_KINDS)
INTEGER = {c for c, kind in COLUMN_KINDS.items() if kind == "int"}
NUMERIC = INTEGER | {c for c, kind in COLUMN_KINDS.items() if kind == "float"}
JSON_CELLS = {c for c, kind in COLUMN_KINDS.items() if kind in ("json", "flag")}
CSV_NAME = "results.csv"
PARQUET_NAME = "results.parquet"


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
    written = [path]
    parquet = write_parquet(out_dir, rows)
    if parquet:
        written.append(parquet)
    return written


def arrow_table(rows: list[dict]):
    """The rows as a ``pyarrow.Table`` with one typed column per :data:`COLUMNS` entry."""
    import pyarrow as pa

    def number(v, kind):
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            return None
        return int(v) if kind is int else float(v)

    arrays, fields = [], []
    for c in COLUMNS:
        values = [r.get(c) for r in rows]
        if c in INTEGER:
            typ, data = pa.int64(), [number(v, int) for v in values]
        elif c in NUMERIC:
            typ, data = pa.float64(), [number(v, float) for v in values]
        elif COLUMN_KINDS[c] == "flag":
            typ, data = pa.bool_(), [None if v is None else bool(v) for v in values]
        elif c in JSON_CELLS:
            typ, data = pa.string(), [None if v is None else json.dumps(v, sort_keys=True) for v in values]
        else:
            typ, data = pa.string(), [None if v is None else str(v) for v in values]
        arrays.append(pa.array(data, type=typ))
        fields.append(pa.field(c, typ))
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields))


def write_parquet(out_dir: str, rows: list[dict]) -> str | None:
    """``results.parquet`` beside the CSV (atomically); None where pyarrow is not installed."""
    try:
        import pyarrow.parquet as pq
    except ImportError:
        return None
    from ..output.files import atomic_path

    path = os.path.join(out_dir, PARQUET_NAME)
    with atomic_path(path, ".parquet") as tmp:
        pq.write_table(arrow_table(rows), tmp)
    return path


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
