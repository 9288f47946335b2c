"""Comparison sheets: one scene through every technique, Blender's engines and the reference.

A sheet is a grid of labelled tiles, one row per method:

    image | visibility (light 1) | visibility error | AO | AO error [| soft-shadow error]

Error maps are drawn against the oracle: for visibility, red where a method lights what is
exactly shadowed, blue where it shadows what is lit, the surface in grey elsewhere; for
AO, the absolute difference to ray-traced AO (black 0, white >= 0.5); when the first light has
a size, a sixth column holds the signed soft-shadow error against rays to its shape (red too
bright, blue too dark).  Labels are drawn
with Blender's ``blf`` into an offscreen, in a strip above each tile, so tile pixels are
exactly the renders' pixels (the tests check this).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..core.lightshape import has_size
from ..core.scene import light_mask
from ..render import registry as technique_registry
from ..render.renderer import to_srgb8
from . import metrics

SOFT_GAIN = 4.0
"""Soft-shadow error tiles show the signed error times this (penumbra errors are a few hundredths)."""
LABEL_HEIGHT = 22
"""Height of a one-line label strip; a label wrapped to more lines gets a taller strip (``LINE_HEIGHT`` each)."""
LABEL_SIZE = 13
LINE_HEIGHT = 16
MAX_LABEL_LINES = 3
GAP = 4
BACKGROUND = (24, 24, 28)


@dataclass
class Tile:
    label: str
    pixels: np.ndarray  # (H, W, 3) uint8, row 0 at the top
    row: int
    col: int
    source: str = ""


def gray(a: np.ndarray, lo: float = 0.0, hi: float = 1.0) -> np.ndarray:
    v = np.clip((np.nan_to_num(a, nan=0.0) - lo) / (hi - lo), 0.0, 1.0)
    return np.repeat(np.round(v * 255).astype(np.uint8)[..., None], 3, axis=-1)


def visibility_error_map(est: np.ndarray, exact: np.ndarray, mask: np.ndarray) -> np.ndarray:
    out = np.zeros(exact.shape + (3,), np.uint8)
    out[np.isfinite(exact)] = (70, 70, 70)
    e, x = np.nan_to_num(est, nan=1.0) >= 0.5, np.nan_to_num(exact, nan=1.0) >= 0.5
    out[mask & e & ~x] = (255, 40, 40)  # lit but exactly shadowed: light leak / peter-panning
    out[mask & ~e & x] = (60, 120, 255)  # shadowed but exactly lit: acne / over-darkening
    return out


def ao_error_map(est: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return gray(np.abs(est - ref), 0.0, 0.5)


def signed_heat_map(error: np.ndarray, hit: np.ndarray, shaded: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 4) linear colours of a signed error in [-1, 1] (+ = too dark): red too bright, blue too dark.

    The same convention as :func:`visibility_error_map`: red where light leaks, blue where a
    surface is darkened that should not be; the surface a dim grey (a quarter of ``shaded``)."""
    h, w = error.shape
    out = np.zeros((h, w, 4), np.float32)
    base = 0.25 * (shaded[..., :3].mean(axis=-1) if shaded is not None else np.ones((h, w)))
    out[..., :3] = np.where(hit, base, 0.0)[..., None]
    e = np.nan_to_num(error)
    red, blue = np.clip(-e, 0, 1), np.clip(e, 0, 1)
    out[..., 0] += red
    out[..., 1] += 0.15 * (red + blue)
    out[..., 2] += blue
    out[..., 3] = 1.0
    return np.clip(out, 0.0, 1.0)


@dataclass
class FrameComparison:
    """One frame against the oracle: figures (the JSON), one summary line per measure, a signed error map."""

    figures: dict
    lines: list
    error: np.ndarray  # (H, W) signed: + where the frame is too dark, - where too bright
    hit: np.ndarray  # (H, W) bool, surface pixels
    warnings: list


def soft_pixels(hard: np.ndarray, mask: np.ndarray, band: int = 8, step: int = 2) -> np.ndarray:
    """Pixels where a soft-shadow reference is worth its rays: every pixel within ``band`` of the hard
    shadow's edge (where penumbrae are) and every ``step``-th pixel elsewhere, (N, 2) rows/cols."""
    near = metrics.dilate(metrics.shadow_boundary(np.where(mask, hard, np.nan)), band) & mask
    grid = np.zeros_like(mask)
    grid[::step, ::step] = True
    return np.argwhere(near | (grid & mask))


def signed_soft_error(estimate: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """reference - estimate where both are known (+: the estimate is too dark), 0 elsewhere."""
    ok = np.isfinite(estimate) & np.isfinite(reference)
    return np.where(ok, reference - np.nan_to_num(estimate), 0.0).astype(np.float32)


def signed_map8(error: np.ndarray, hit: np.ndarray, shaded: np.ndarray | None = None) -> np.ndarray:
    """:func:`signed_heat_map` as 8-bit sRGB RGB for a sheet tile."""
    return to_srgb8(signed_heat_map(error, hit, shaded))[..., :3]


def compare_frame(
    scene, frame, names, ao_rays: int = 16, max_ao_pixels: int = 20000, soft_rays: int = 32
) -> FrameComparison:
    """Score a frame rendered with ``passes=True`` against exact ray casts (every light) and ray-traced AO.

    Shadows: :func:`metrics.shadow_metrics` per light over the pixels it can light, and for a
    light with a size also :func:`metrics.soft_shadow_metrics` against ``soft_rays`` rays to its
    shape (the error map then shows the signed soft error); AO:
    :func:`metrics.continuous_metrics` on at most ``max_ao_pixels`` surface pixels (rays are
    hashed per pixel, so a subset gives the same answer per pixel)."""
    from .oracle import Oracle

    pos, nor = frame.passes["position"], frame.passes["normal"]
    hit = np.all(np.isfinite(pos), axis=-1)
    oracle = Oracle(scene)
    height, width = hit.shape
    figures = {"technique": frame.technique, "width": width, "height": height, "lights": []}
    error = np.zeros(hit.shape, np.float32)
    kinds = {technique_registry.REGISTRY[n].kind for n in names}
    lines, warnings = [], []
    if "shadow" in kinds and scene.lights and "visibility" in frame.passes:
        vis = frame.passes["visibility"]
        for i, light in enumerate(scene.lights):
            mask = light_mask(light, pos, nor)
            exact = oracle.shadow_visibility(pos, nor, light, mask=mask)
            m = metrics.shadow_metrics(vis[i], exact, mask)
            entry = {"type": light.type, **m}
            line = f"light {i + 1}: {100 * m['mismatch']:.2f}% ({100 * m['interior_mismatch']:.2f}% interior)"
            if has_size(light) and light.cast_shadow:
                ref = oracle.soft_visibility(
                    pos, nor, light, rays=soft_rays, pixels=soft_pixels(exact, mask), mask=mask
                )
                entry["soft"] = metrics.soft_shadow_metrics(vis[i], ref, mask)
                line += f", penumbra MAE {entry['soft']['penumbra_mae']:.3f}"
                error += signed_soft_error(vis[i], ref)
            else:
                diff = np.where(mask & np.isfinite(exact), (exact >= 0.5).astype(np.float32) - (vis[i] >= 0.5), 0.0)
                error += diff.astype(np.float32)  # +1: shadowed but should be lit (too dark)
            figures["lights"].append(entry)
            lines.append(line)
        error = np.clip(error, -1.0, 1.0)
    if "ao" in kinds and "ao" in frame.passes:
        ao = frame.passes["ao"]
        if ao.shape != hit.shape:
            warnings.append("AO pass is not at the frame's resolution: AO not compared")
        else:
            ao_name = next(n for n in names if technique_registry.REGISTRY[n].kind == "ao")
            # the radius the frame used (resolved settings hold every key), else the technique's declared default
            declared = technique_registry.REGISTRY[ao_name].defaults
            radius = float({**declared, **frame.settings.get(ao_name, {})}["radius"])
            rows, cols = np.nonzero(hit)
            step = max(1, int(np.ceil(len(rows) / max_ao_pixels)))
            pixels = np.stack([rows[::step], cols[::step]], axis=1)
            ref = oracle.ambient_occlusion(pos, nor, radius, rays=ao_rays, pixels=pixels)
            m = metrics.continuous_metrics(ao, ref)
            figures["ao"] = m
            lines.append(f"AO: MAE {m['mae']:.3f}, correlation {m['correlation']:.3f}")
            ao_err = np.where(np.isfinite(ref), ref - ao, 0.0)  # > 0: too dark
            error = np.where(np.isfinite(ref), np.clip(error + ao_err, -1, 1), error)
    return FrameComparison(figures, lines, error.astype(np.float32), hit, warnings)


def default_ao_radius(settings: dict | None = None) -> float:
    """The AO radius the frames render with: the AO technique's ``radius`` setting as asked, else its default."""
    ao = next(c for c in technique_registry.REGISTRY.values() if c.kind == "ao" and "radius" in c.defaults)
    return float({**ao.defaults, **(settings or {}).get(ao.name, {})}["radius"])


@dataclass
class _Reference:
    """What every row of a sheet is scored against: the bare frame's surface, light 1's exact (and soft)
    visibility and mask, ray-traced AO."""

    pos: np.ndarray
    exact: np.ndarray | None
    mask: np.ndarray | None
    ao: np.ndarray
    soft: np.ndarray | None


def _reference(scene, base, ao_radius: float):
    from .oracle import Oracle

    pos, nor = base.passes["position"], base.passes["normal"]
    oracle = Oracle(scene)
    light = scene.lights[0] if scene.lights else None
    exact = oracle.shadow_visibility(pos, nor, light) if light else None
    mask = light_mask(light, pos, nor) if light else None
    ao_ref = oracle.ambient_occlusion(pos, nor, ao_radius, rays=32)
    soft = None
    if light and has_size(light):  # the first light has a size: score penumbrae too
        soft = oracle.soft_visibility(pos, nor, light, rays=64, pixels=soft_pixels(exact, mask), mask=mask)
    return _Reference(pos, exact, mask, ao_ref, soft), oracle


def _reference_row(tiles: list[Tile], figures: dict, ref: _Reference, base, oracle, ao_radius: float) -> None:
    """Row 0: the bare render and the ground truth the error maps are drawn against."""
    tiles.append(Tile("none: bare lit render", base.srgb8()[..., :3], 0, 0, source="none"))
    if ref.exact is not None:
        tiles.append(Tile("exact visibility (light 1, ray cast)", gray(ref.exact), 0, 1, source="reference"))
    if ref.soft is not None:
        tiles.append(Tile("soft visibility (light 1, 64 rays, edge band)", gray(ref.soft), 0, 5, source="reference"))
    tiles.append(Tile(f"ray-traced AO (radius {ao_radius:.2f})", gray(ref.ao), 0, 3, source="reference"))
    figures["methods"]["none"] = {"frame_ms": base.timings["total"]}
    shadowed = (
        metrics.shadow_metrics(ref.exact, ref.exact, ref.mask)["shadowed_fraction"] if ref.exact is not None else None
    )
    figures["reference"] = {"shadowed_fraction_light0": shadowed, "oracle_build_s": oracle.build_seconds}


def _method_row(tiles: list[Tile], figures: dict, ref: _Reference, name: str, image, vis=None, ao=None) -> None:
    """One method's row: its image, light 1's visibility and its error, AO and its error, the soft error."""
    row = len({t.row for t in tiles})
    entry: dict = {}
    tiles.append(Tile(f"{name}", image, row, 0, source=name))
    if vis is not None and ref.exact is not None:
        m = metrics.shadow_metrics(vis, ref.exact, ref.mask)
        entry["shadow_light0"] = m
        tiles.append(Tile(f"{name}: visibility (light 1)", gray(vis), row, 1, source=name))
        if ref.soft is not None:
            sm = metrics.soft_shadow_metrics(vis, ref.soft, ref.mask)
            entry["soft_light0"] = sm
            error = signed_map8(SOFT_GAIN * signed_soft_error(vis, ref.soft), np.isfinite(ref.pos[..., 0]))
            tiles.append(Tile(f"soft error x{SOFT_GAIN:g}: penumbra MAE {sm['penumbra_mae']:.3f}", error, row, 5, name))
        label = f"mismatch {100 * m['mismatch']:.2f}%, interior {100 * m['interior_mismatch']:.3f}%"
        tiles.append(Tile(label, visibility_error_map(vis, ref.exact, ref.mask), row, 2, source=name))
    if ao is not None:
        m = metrics.continuous_metrics(ao, ref.ao)
        entry["ao"] = m
        tiles.append(Tile(f"{name}: AO", gray(ao), row, 3, source=name))
        label = f"AO error: MAE {m['mae']:.3f}, r {m['correlation']:.2f}"
        tiles.append(Tile(label, ao_error_map(ao, ref.ao), row, 4, source=name))
    figures["methods"][name] = entry


def build_tiles(
    renderer,
    scene,
    width: int,
    height: int,
    peers=("workbench", "eevee", "cycles"),
    ao_radius: float | None = None,
    samples: int = 16,
    log=print,
    settings: dict | None = None,
) -> tuple[list[Tile], dict]:
    """Render everything and return the tiles and a metrics dict (also what the JSON holds).

    ``log(name)`` is called before each step (the reference, each technique, each engine): a progress bar's
    ``step``.  ``ao_radius`` defaults to the radius the AO technique renders with (its setting)."""
    view = scene.camera.view(width, height)
    ao_radius = ao_radius if ao_radius is not None else default_ao_radius(settings)
    log("reference")
    base = renderer.render(scene, view, "none", passes=True)
    ref, oracle = _reference(scene, base, ao_radius)
    tiles: list[Tile] = []
    figures: dict = {"width": width, "height": height, "ao_radius": ao_radius, "methods": {}}
    _reference_row(tiles, figures, ref, base, oracle, ao_radius)
    for names in technique_registry.expand_all():
        label = technique_registry.technique_label(names)
        log(label)
        frame = renderer.render(scene, view, names, settings, passes=True)
        vis = frame.passes["visibility"][0] if "visibility" in frame.passes and scene.lights else None
        _method_row(tiles, figures, ref, label, frame.srgb8()[..., :3], vis=vis, ao=frame.passes.get("ao"))
        figures["methods"][label]["frame_ms"] = frame.timings["total"]
    if peers:
        from .peers import PeerScene

        with PeerScene(scene, width, height) as peer:
            for engine in peers:
                log(engine)
                img, secs = peer.frame(engine, samples)
                vis = peer.visibility(engine, 0, samples) if scene.lights else None
                ao = peer.ambient_occlusion(engine, ao_radius, samples * 4) if engine != "workbench" else None
                _method_row(tiles, figures, ref, engine, to_srgb8(img)[..., :3], vis=vis, ao=ao)
                figures["methods"][engine]["frame_ms"] = secs * 1000.0
    return tiles, figures


def steps(peers=("workbench", "eevee", "cycles")) -> int:
    """How many times :func:`build_tiles` calls ``log``: the reference, each technique set, each engine."""
    return 1 + len(technique_registry.expand_all()) + len(peers or ())


def wrap_label(text: str, width: float, measure, max_lines: int = MAX_LABEL_LINES) -> list[str]:
    """``text`` in lines no wider than ``width`` (``measure(s)`` gives a string's width), broken at spaces so a
    figure ("0.24%,") is never split, and after the ``+`` of a combination too wide alone ("shadow-map+" /
    "ssao:"); a piece still wider than ``width``, or what is left after ``max_lines``, is cut with an ellipsis."""

    def clip(line: str) -> str:
        while line and measure(line + "…") > width:
            line = line[:-1]
        return line + "…"

    tokens = []  # (piece, what joins it to the one before): a word too wide alone breaks after its "+"
    for word in text.split():
        pieces = re.findall(r"[^+]+\+?|\+", word) if measure(word) > width else [word]
        tokens += [(piece, " " if i == 0 else "") for i, piece in enumerate(pieces)]
    lines: list[str] = []
    for piece, sep in tokens:
        if lines and measure(lines[-1] + sep + piece) <= width:
            lines[-1] += sep + piece
        else:
            lines.append(piece)
    lines = [line if measure(line) <= width else clip(line) for line in lines] or [""]
    if len(lines) > max_lines:
        lines = lines[: max_lines - 1] + [clip(" ".join(lines[max_lines - 1 :]))]
    return lines


def _draw_text(sheet_w: int, sheet_h: int, texts) -> np.ndarray:
    """``texts`` ``[(x, y, line), ...]`` (y of the line's top, row 0 at the top) drawn with ``blf``: (H, W, 4)."""
    import blf
    import bpy  # noqa: F401
    import gpu
    from mathutils import Matrix

    from ..core.gpu_util import buffer_to_numpy

    off = gpu.types.GPUOffScreen(sheet_w, sheet_h, format="RGBA8")
    try:
        with off.bind():
            fb = gpu.state.active_framebuffer_get()
            fb.clear(color=(0.0, 0.0, 0.0, 0.0))
            with gpu.matrix.push_pop(), gpu.matrix.push_pop_projection():
                gpu.matrix.load_matrix(Matrix.Identity(4))
                proj = Matrix.Identity(4)
                proj[0][0], proj[1][1], proj[0][3], proj[1][3] = 2.0 / sheet_w, 2.0 / sheet_h, -1.0, -1.0
                gpu.matrix.load_projection_matrix(proj)
                blf.size(0, LABEL_SIZE)
                blf.color(0, 0.92, 0.92, 0.92, 1.0)
                for x, y, text in texts:
                    blf.position(0, x, sheet_h - y - 14, 0)  # framebuffer rows count from the bottom
                    blf.draw(0, text)
            buf = fb.read_color(0, 0, sheet_w, sheet_h, 4, 0, "UBYTE")
        return buffer_to_numpy(buf).reshape(sheet_h, sheet_w, 4)[::-1]
    finally:
        off.free()


def _measure():
    """A string's width in pixels at the labels' font size."""
    import blf
    import bpy  # noqa: F401

    blf.size(0, LABEL_SIZE)
    return lambda text: blf.dimensions(0, text)[0]


def contact_sheet(tiles: list[Tile], width: int, height: int, title: str = "") -> tuple[np.ndarray, list[dict]]:
    """Lay tiles out on a grid with a label strip above each; return the sheet and tile boxes.

    Labels wrap at spaces to fit their tile (the strips grow to the longest label's lines, at most
    ``MAX_LABEL_LINES``), and only the strips take text, so tile pixels stay the renders' pixels."""
    measure = _measure()
    wrapped = {id(t): wrap_label(t.label, width - 4, measure) for t in tiles}
    label_h = LABEL_HEIGHT + LINE_HEIGHT * (max(len(v) for v in wrapped.values()) - 1)
    rows = max(t.row for t in tiles) + 1
    cols = max(t.col for t in tiles) + 1
    top = LABEL_HEIGHT + GAP if title else 0
    cell_w, cell_h = width + GAP, height + label_h + GAP
    sheet_w, sheet_h = cols * cell_w + GAP, top + rows * cell_h + GAP
    sheet = np.empty((sheet_h, sheet_w, 3), np.uint8)
    sheet[:] = BACKGROUND
    boxes, texts = [], []
    for t in tiles:
        x = GAP + t.col * cell_w
        y = top + GAP + t.row * cell_h + label_h
        sheet[y : y + height, x : x + width] = t.pixels
        boxes.append(
            {"label": t.label, "source": t.source, "x": x, "y": y, "w": width, "h": height, "row": t.row, "col": t.col}
        )
        texts += [(x + 2, y - label_h + 6 + LINE_HEIGHT * i, line) for i, line in enumerate(wrapped[id(t)])]
    if title:  # the title's strip spans the sheet
        texts.append((GAP + 2, GAP + 6, title))
    text = _draw_text(sheet_w, sheet_h, texts)
    alpha = text[..., 3:4].astype(np.float32) / 255.0
    strips = np.zeros((sheet_h, sheet_w, 1), bool)
    for b in boxes:
        strips[b["y"] - label_h : b["y"], b["x"] : b["x"] + width] = True
    if title:
        strips[:top] = True
    blended = sheet * (1 - alpha) + text[..., :3] * alpha
    sheet = np.where(strips, np.round(blended), sheet).astype(np.uint8)
    return sheet, boxes


def write_sheet(path: str, sheet: np.ndarray) -> None:
    """Write a contact sheet (H, W, 3 uint8) as an opaque RGBA PNG (atomically)."""
    from ..output import files

    rgba = np.empty(sheet.shape[:2] + (4,), np.uint8)
    rgba[..., :3], rgba[..., 3] = sheet, 255
    files.write_png(path, rgba)
