"""``scripts/sweep.py --report``: the results table as a Markdown page with plots.

One point per (technique, settings) — averaged over the sweep's meshes, rigs, cameras and sizes —
placed by its cost (median frame time) against each fidelity figure: shadow mismatch, interior
mismatch, AO mean absolute error.  Points no other point beats on both cost and error (the Pareto
front) are ringed and starred in the table: those are the settings worth choosing from.
Plots are SVG files written by hand (no plotting library), beside ``report.md`` in ``plots/``.
"""

from __future__ import annotations

import math
import os
from html import escape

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


def _ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    if hi <= lo:
        hi = lo + (abs(lo) or 1.0)
    raw = (hi - lo) / n
    mag = 10 ** math.floor(math.log10(raw))
    step = min((m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw), default=10 * mag)
    start = math.floor(lo / step) * step
    return [start + i * step for i in range(int(math.ceil((hi - start) / step)) + 1)]


def scatter_svg(pts: list[dict], key: str, title: str, scale: float, unit: str, colors: dict) -> str:
    """An SVG scatter plot: frame ms (x) against one figure (y), one colour per technique."""
    W, H, L, R, T, B = 720, 440, 70, 190, 36, 50
    xs = [p["frame_ms"] for p in pts]
    ys = [p[key] * scale for p in pts]
    xt = _ticks(0.0, max(xs) * 1.05)
    yt = _ticks(0.0, max(ys) * 1.1 if max(ys) > 0 else 1.0)
    x0, x1, y0, y1 = xt[0], xt[-1], yt[0], yt[-1]

    def px(x):
        return L + (x - x0) / (x1 - x0) * (W - L - R)

    def py(y):
        return H - B - (y - y0) / (y1 - y0) * (H - T - B)

    s = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" '
        'font-family="sans-serif" font-size="12">',
        f'<rect width="{W}" height="{H}" fill="white"/>',
        f'<text x="{L}" y="22" font-size="15" font-weight="bold">{escape(title)} against frame time</text>',
    ]
    for t in xt:
        s.append(f'<line x1="{px(t):.1f}" y1="{T}" x2="{px(t):.1f}" y2="{H - B}" stroke="#e6e6e6"/>')
        s.append(f'<text x="{px(t):.1f}" y="{H - B + 16}" text-anchor="middle">{t:g}</text>')
    for t in yt:
        s.append(f'<line x1="{L}" y1="{py(t):.1f}" x2="{W - R}" y2="{py(t):.1f}" stroke="#e6e6e6"/>')
        s.append(f'<text x="{L - 6}" y="{py(t) + 4:.1f}" text-anchor="end">{t:g}</text>')
    s.append(f'<rect x="{L}" y="{T}" width="{W - L - R}" height="{H - T - B}" fill="none" stroke="#444"/>')
    s.append(f'<text x="{(L + W - R) / 2}" y="{H - 12}" text-anchor="middle">frame time (ms, median)</text>')
    s.append(
        f'<text x="16" y="{(T + H - B) / 2}" text-anchor="middle" transform="rotate(-90 16 {(T + H - B) / 2})">'
        f"{escape(title)}{' (' + unit + ')' if unit else ''}</text>"
    )
    front = sorted((p for p in pts if p.get(f"pareto_{key}")), key=lambda p: p["frame_ms"])
    if len(front) > 1:
        path = " ".join(f"{px(p['frame_ms']):.1f},{py(p[key] * scale):.1f}" for p in front)
        s.append(f'<polyline points="{path}" fill="none" stroke="#999" stroke-dasharray="4 3"/>')
    for p in pts:
        x, y, c = px(p["frame_ms"]), py(p[key] * scale), colors[p["technique"]]
        tip = escape(f"{p['technique']} {p['settings']}: {p['frame_ms']:.1f} ms, {p[key] * scale:.4g}{unit}")
        s.append(
            f'<circle cx="{x:.1f}" cy="{y:.1f}" r="5" fill="{c}" fill-opacity="0.85"><title>{tip}</title></circle>'
        )
        if p.get(f"pareto_{key}"):
            s.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="8.5" fill="none" stroke="{c}"/>')
        s.append(f'<text x="{x + 7:.1f}" y="{y - 7:.1f}" font-size="10" fill="#333">{p["n"]}</text>')
    for i, (tech, c) in enumerate(colors.items()):
        if not any(p["technique"] == tech for p in pts):
            continue
        y = T + 14 + 18 * i
        s.append(f'<circle cx="{W - R + 16}" cy="{y - 4}" r="5" fill="{c}"/>')
        s.append(f'<text x="{W - R + 26}" y="{y}">{escape(tech)}</text>')
    s.append("</svg>")
    return "\n".join(s) + "\n"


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
        "Each point is one technique with one point of its settings grid, averaged over the sweep's meshes, light "
        "rigs, cameras and sizes: cost is the median frame time (GPU-synchronised passes), fidelity is measured "
        "against the ray-cast oracle (mismatch: share of lightable pixels whose hard visibility is wrong; interior: "
        "the same away from shadow edges; AO: mean absolute error against ray-traced AO). Ringed points and ★ rows "
        "are the Pareto front: nothing else in the sweep is both cheaper and more faithful.",
        "",
    ]
    for key, title, _scale, _unit in FIGURES:
        if key in plots:
            out += [f"## {title[0].upper() + title[1:]}", "", f"![{title} against frame time]({plots[key]})", ""]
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
    pts = points(rows)
    techs = sorted({p["technique"] for p in pts})
    colors = {t: PALETTE[i % len(PALETTE)] for i, t in enumerate(techs)}
    plots = {}
    for key, title, scale, unit in FIGURES:
        have = [p for p in pts if p[key] is not None and p["frame_ms"] is not None]
        if not have:
            continue
        rel = f"plots/{key}.svg"
        with atomic_path(os.path.join(out_dir, rel), ".svg") as tmp:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(scatter_svg(have, key, title, scale, unit, colors))
        plots[key] = rel
    page = os.path.join(out_dir, REPORT_NAME)
    with atomic_path(page, ".md") as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(markdown(rows, plots))
    return page
