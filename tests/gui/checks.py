"""Pixel checks of the real-window tier: the screen against the overlay's own frame.

Shadows over Blender multiplies Blender's *linear* shading by the factor f (the overlay buffer is composited
before the display encoding), so a screen pixel over shadow is ``srgb(f * linear(plain))``; where f = 1 the
screen is the plain view, byte for byte.  The comparisons leave out the view's edges, where Blender's header,
toolbar and navigation gizmos are drawn over the view (region overlap).
"""

from __future__ import annotations

import numpy as np

INNER = (slice(70, -20), slice(70, -130))
"""The part of a 3D view region compared: below the header and tool settings, right of the toolbar, left of the
navigation gizmos."""


def view_crop(run, name: str) -> np.ndarray:
    """Screenshot ``name`` cut to the 3D view region it was taken for, float (H, W, 3), row 0 at the top."""
    img, meta = run.shot(name)
    x, y, w, h = meta["view"]
    top = meta["window"][3] - (y + h)
    return img[top : top + h, x : x + w].astype(np.float64)


def decode(c):
    c = np.asarray(c, np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def encode(lin):
    lin = np.clip(lin, 0.0, 1.0)
    return 255.0 * np.where(lin <= 0.0031308, lin * 12.92, 1.055 * lin ** (1 / 2.4) - 0.055)


def shadow_errors(run, name: str) -> dict:
    """How far screenshot ``name`` is from ``srgb(f * linear(name_plain))``, f the overlay's saved factor."""
    plain, shot = view_crop(run, f"{name}_plain"), view_crop(run, name)
    f = np.load(f"{run.out}/{name}.npy")
    assert f.shape == plain.shape[:2], f"{name}: the overlay frame is {f.shape}, the view {plain.shape[:2]}"
    plain, shot, f = plain[INNER], shot[INNER], f[INNER]
    predicted = encode(decode(plain) * f[..., None])
    err = np.abs(predicted - shot).max(axis=2)
    shadow, lit = f < 0.9, f > 0.999
    return {
        "shadow_fraction": float(shadow.mean()),
        "darkened_fraction": float((shot.mean(axis=2) < plain.mean(axis=2) - 1.5).mean()),
        "shadow_p90": float(np.percentile(err[shadow], 90)) if shadow.any() else 0.0,
        "lit_unchanged": float((np.abs(shot - plain).max(axis=2)[lit] <= 2).mean()),
    }


LIT_UNCHANGED = 0.98
"""Share of the pixels the overlay's factor leaves lit that must be unchanged on screen.  Two screenshots of one
unchanged view differ in about 1 % of them on this loaded machine (0.987-0.990 measured in views the overlay
cannot touch there), so 0.98 keeps the check (an overlay that darkens lit pixels drops far below) without flakes."""


def assert_shadows_where_the_frame_says(run, name: str, p90: float = 4.0, lit: float = LIT_UNCHANGED) -> dict:
    e = shadow_errors(run, name)
    assert e["shadow_fraction"] > 0.01, f"{name}: the overlay's factor shows almost no shadow: {e}"
    assert e["shadow_p90"] <= p90, f"{name}: the screen is not darkened as the overlay's factor says: {e}"
    assert e["lit_unchanged"] >= lit, f"{name}: the overlay changed pixels it has no shadow on: {e}"
    assert e["darkened_fraction"] > 0.5 * e["shadow_fraction"], f"{name}: too few pixels darkened: {e}"
    return e


def orange(img) -> np.ndarray:
    """Blender's selection outline (the active object's orange)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 200) & (g > 120) & (g < 190) & (b < 110)


def axis_lines(img) -> np.ndarray:
    """The grid's red X and green Y axis lines (and the navigation gizmo's axes)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return ((r > g + 60) & (r > b + 40)) | ((g > r + 40) & (g > b + 40))
