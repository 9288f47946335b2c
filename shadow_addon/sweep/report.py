"""``scripts/sweep.py --report``: the results table as a Markdown page with plots.

One point per (technique, settings) — averaged over the sweep's meshes, rigs, cameras and sizes —
placed by its cost (median frame time) against each fidelity figure: shadow mismatch, interior
mismatch, AO mean absolute error.  Points no other point beats on both cost and error (the Pareto
front) are ringed and starred in the table: those are the settings worth choosing from.
Plots are drawn with matplotlib, PNG (shown in the page) and SVG, beside ``report.md`` in ``plots/``:
one panel per mesh and/or size where the sweep has several (averaging them away hid what differs),
one colour per technique and one marker per setting (a legend names them: no labels to collide),
min-max bars where a point covers several items (rigs, cameras: its repeats), and a note under a
plot whose averages cover unequal item sets (after errors).
"""

from __future__ import annotations

import math
import os

from . import table

FIGURES = [
    ("mismatch", "shadow mismatch", 100.0, "%"),
    ("interior_mismatch", "interior shadow mismatch", 100.0, "%"),
    ("ao_mae", "AO mean absolute error", 1.0, ""),
]
PALETTE = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#7f7f7f"]
REPORT_NAME = "report.md"


class ReportError(ValueError):
    pass


def _mean(values):
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return sum(vals) / len(vals) if vals else None


def points(rows: list[dict]) -> list[dict]:
    """One entry per (technique, settings): mean cost and figures over the rows without errors."""
    groups: dict = {}
    for r in rows:
        if r.get("error"):
            continue
        groups.setdefault((r["technique"], r.get("settings_label") or "defaults"), []).append(r)
    out = []
    for (tech, label), rs in sorted(groups.items()):
        p = {"technique": tech, "settings": label, "items": len(rs), "frame_ms": _mean(r.get("frame_ms") for r in rs)}
        for key, *_ in FIGURES + [("ao_correlation",)]:
            p[key] = _mean(r.get(key) for r in rs)
        out.append(p)
    for i, p in enumerate(out, 1):
        p["n"] = i
    for key, *_ in FIGURES:
        pts = [p for p in out if p[key] is not None and p["frame_ms"] is not None]
        for p in pts:
            p[f"pareto_{key}"] = not any(
                q is not p
                and q["frame_ms"] <= p["frame_ms"]
                and q[key] <= p[key]
                and (q["frame_ms"] < p["frame_ms"] or q[key] < p[key])
                for q in pts
            )
    return out


MARKERS = ["o", "s", "^", "D", "v", "P", "X", "<", ">", "*", "h", "p"]
MAX_PANELS = 12


def panel_keys(rows: list[dict]) -> tuple[list[str], callable]:
    """How the plots split into panels: one per mesh and/or size where the sweep has several (at most
    :data:`MAX_PANELS`; beyond that one panel of all), and the function giving a row's panel."""
    good = [r for r in rows if not r.get("error")]
    meshes = sorted({r["mesh_name"] for r in good})
    sizes = sorted({f"{int(r['width'])}x{int(r['height'])}" for r in good if r.get("width")})
    by_mesh, by_size = len(meshes) > 1, len(sizes) > 1
    if len(meshes) ** by_mesh * len(sizes) ** by_size > MAX_PANELS:
        by_mesh = by_size = False

    def key(r):
        parts = [r["mesh_name"]] if by_mesh else []
        if by_size:
            parts.append(f"{int(r['width'])}x{int(r['height'])}")
        return ", ".join(parts) or "all items"

    return sorted({key(r) for r in good}), key


def panel_points(rows: list[dict], key: str, panel_of) -> dict[str, list[dict]]:
    """Per panel: one point per (technique, settings) with the mean, min and max of frame time and ``key``
    over its rows (several rigs, cameras, meshes or sizes in one panel are its repeats)."""
    groups: dict = {}
    for r in rows:
        if r.get("error") or r.get(key) is None or r.get("frame_ms") is None:
            continue
        groups.setdefault(panel_of(r), {}).setdefault((r["technique"], r.get("settings_label") or "defaults"), [])
        groups[panel_of(r)][(r["technique"], r.get("settings_label") or "defaults")].append(r)
    out = {}
    for panel, by_setting in groups.items():
        pts = []
        for (tech, label), rs in sorted(by_setting.items()):
            xs = [float(r["frame_ms"]) for r in rs]
            ys = [float(r[key]) for r in rs]
            pts.append(
                {
                    "technique": tech,
                    "settings": label,
                    "items": len(rs),
                    "x": sum(xs) / len(xs),
                    "x_range": (min(xs), max(xs)),
                    "y": sum(ys) / len(ys),
                    "y_range": (min(ys), max(ys)),
                }
            )
        out[panel] = pts
    return out


def unequal_note(rows: list[dict], key: str) -> str | None:
    """A sentence where the averages of one figure cover unequal item sets (errors removed some items)."""
    counts: dict = {}
    for r in rows:
        if r.get("error") or r.get(key) is None:
            continue
        label = f"{r['technique']} {r.get('settings_label') or 'defaults'}"
        counts[label] = counts.get(label, 0) + 1
    if len(set(counts.values())) <= 1:
        return None
    lo, hi = min(counts.values()), max(counts.values())
    short = sorted(k for k, v in counts.items() if v < hi)
    return (
        f"Averages cover unequal item sets: {len(short)} of {len(counts)} settings have fewer items "
        f"({lo} to {hi}; first: {short[0]}), usually because some of their items failed."
    )


def figure(rows: list[dict], key: str, title: str, scale: float, unit: str, colors: dict):
    """A matplotlib figure: one panel per mesh/size, frame time (x) against ``key`` (y), one colour per
    technique and one marker per setting, min-max bars where a point has several items, a shared legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels, panel_of = panel_keys(rows)
    data = panel_points(rows, key, panel_of)
    panels = [p for p in panels if p in data]
    n = len(panels)
    cols = min(n, 3)
    nrows = -(-n // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.6 * cols + 3.2, 3.6 * nrows + 0.8), squeeze=False)
    settings_of: dict = {}
    for ps in data.values():
        for p in ps:
            settings_of.setdefault(p["technique"], [])
            if p["settings"] not in settings_of[p["technique"]]:
                settings_of[p["technique"]].append(p["settings"])
    handles = {}
    for ax, panel in zip(axes.flat, panels):
        for p in data[panel]:
            c = colors[p["technique"]]
            m = MARKERS[settings_of[p["technique"]].index(p["settings"]) % len(MARKERS)]
            x, y = p["x"], p["y"] * scale
            spread = p["items"] > 1
            xerr = [[x - p["x_range"][0]], [p["x_range"][1] - x]] if spread else None
            yerr = [[y - p["y_range"][0] * scale], [p["y_range"][1] * scale - y]] if spread else None
            ax.errorbar(x, y, xerr=xerr, yerr=yerr, fmt="none", ecolor=c, alpha=0.45, elinewidth=1, capsize=2)
            h = ax.scatter([x], [y], color=c, marker=m, s=46, edgecolors="black", linewidths=0.5, zorder=3)
            handles.setdefault(f"{p['technique']}: {p['settings']}", h)
        ax.set_title(panel, fontsize=10)
        ax.set_xlabel("frame time (ms, median per item)", fontsize=9)
        ax.set_ylabel(f"{title}{' (' + unit + ')' if unit else ''}", fontsize=9)
        ax.grid(True, color="#e6e6e6")
        ax.set_xlim(left=0)
        ax.set_ylim(bottom=0)
        ax.tick_params(labelsize=8)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle(f"{title[0].upper() + title[1:]} against frame time (bars: min-max over the items)", fontsize=12)
    fig.legend(
        list(handles.values()), list(handles), loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8, frameon=False
    )
    fig.tight_layout()
    return fig


def _fmt(v, scale=1.0, digits=4):
    return "-" if v is None else f"{v * scale:.{digits}g}"


def markdown(rows: list[dict], plots: dict[str, str]) -> str:
    pts = points(rows)
    errors = [r for r in rows if r.get("error")]
    meshes = sorted({r["mesh_name"] for r in rows})
    techniques = sorted({r["technique"] for r in rows})
    sizes = sorted({f"{int(r['width'])}x{int(r['height'])}" for r in rows if r.get("width")})
    workers = sorted({str(r["worker"]) for r in rows if r.get("worker")})
    busy = sum(r.get("wall_s") or 0.0 for r in rows)
    out = [
        "# Sweep report",
        "",
        f"{len(rows)} items ({len(errors)} with errors): {len(meshes)} meshes ({', '.join(meshes)}), "
        f"techniques {', '.join(techniques)}, sizes {', '.join(sizes)}; {len(workers)} worker(s), "
        f"{busy:.1f} s of rendering in all.",
        "",
        "In the plots, each point is one technique with one point of its settings grid in one panel (one panel "
        "per mesh and size where the sweep has several), averaged over that panel's items (light rigs, cameras), "
        "with bars from the least to the most of them; the table averages over every item. Cost is the median "
        "frame time (GPU-synchronised passes); fidelity is measured against the ray-cast oracle (mismatch: share of "
        "lightable pixels whose hard visibility is wrong; interior: the same away from shadow edges; AO: mean "
        "absolute error against ray-traced AO). ★ rows are the Pareto front: nothing else in the sweep is both "
        "cheaper and more faithful.",
        "",
    ]
    for key, title, _scale, _unit in FIGURES:
        if key in plots:
            png, svg = plots[key]
            out += [f"## {title[0].upper() + title[1:]}", "", f"![{title} against frame time]({png})", ""]
            out += [f"[SVG]({svg})", ""]
            note = unequal_note(rows, key)
            if note:
                out += [f"*{note}*", ""]
    if not plots:
        out += ["No fidelity figures in this sweep (set `fidelity: true` in the sweep file to get them).", ""]
    out += [
        "## Every setting",
        "",
        "| # | technique | settings | items | frame ms | mismatch % | interior % | AO MAE | AO r |",
        "| ---: | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for p in pts:

        def star(key, p=p):
            return " ★" if p.get(f"pareto_{key}") else ""

        out.append(
            f"| {p['n']} | {p['technique']} | {p['settings']} | {p['items']} | {_fmt(p['frame_ms'], digits=4)} | "
            f"{_fmt(p['mismatch'], 100)}{star('mismatch')} | {_fmt(p['interior_mismatch'], 100)}"
            f"{star('interior_mismatch')} | {_fmt(p['ao_mae'])}{star('ao_mae')} | "
            f"{_fmt(p['ao_correlation'], digits=3)} |"
        )
    if errors:
        out += ["", f"## Errors ({len(errors)})", "", "| item | error |", "| --- | --- |"]
        for r in errors:
            out.append(f"| {r['item']} | {str(r['error']).replace('|', '/')} |")
    return "\n".join(out) + "\n"


def write(out_dir: str) -> str:
    """Write ``report.md`` and ``plots/*.svg`` in ``out_dir`` from its ``results.csv``; return the page's path."""
    from ..output.files import atomic_path

    path = os.path.join(out_dir, table.CSV_NAME)
    if not os.path.exists(path):
        raise ReportError(f"{path}: no results table (run the sweep first)")
    try:
        rows = table.read(path)
    except (OSError, ValueError, KeyError) as exc:
        raise ReportError(f"{path}: cannot read the results table ({exc})") from None
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise ReportError(
            "--report draws with matplotlib, which is not installed here (pip install matplotlib)"
        ) from None
    pts = points(rows)
    techs = sorted({p["technique"] for p in pts})
    colors = {t: PALETTE[i % len(PALETTE)] for i, t in enumerate(techs)}
    plots = {}
    for key, title, scale, unit in FIGURES:
        if not any(p[key] is not None and p["frame_ms"] is not None for p in pts):
            continue
        import matplotlib.pyplot as plt

        fig = figure(rows, key, title, scale, unit, colors)
        try:
            for ext in ("png", "svg"):
                with atomic_path(os.path.join(out_dir, f"plots/{key}.{ext}"), "." + ext) as tmp:
                    fig.savefig(tmp, format=ext, dpi=110, bbox_inches="tight")
        finally:
            plt.close(fig)
        plots[key] = (f"plots/{key}.png", f"plots/{key}.svg")
    page = os.path.join(out_dir, REPORT_NAME)
    with atomic_path(page, ".md") as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(markdown(rows, plots))
    return page
