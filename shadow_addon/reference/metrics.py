"""Error figures every technique is held to (see the foundation issue for the definitions).

- **mismatch**: over the pixels a light can light (``mask``: surface, N.L > 0.1, inside a
  spot's cone), the share where ``estimate >= 0.5`` disagrees with exact visibility;
- **interior mismatch**: the same, leaving out pixels within ``band`` pixels of an exact
  shadow boundary (what filtering cannot excuse: acne, peter-panning, light leaks);
- mean absolute error and Pearson correlation for continuous passes (AO);
- soft shadows (:func:`soft_shadow_metrics`): MAE over what the light can light, MAE inside
  the reference's penumbra (0.02 < reference < 0.98) and how wide the penumbra is against the
  reference's (the ratio of penumbra pixels: an area measure of width along every edge).
"""

from __future__ import annotations

import numpy as np


def dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    """Binary dilation with a (2r+1)^2 square, by shifted ORs (no SciPy)."""
    out = mask.copy()
    h, w = mask.shape
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            if dx == 0 and dy == 0:
                continue
            src = mask[max(0, -dy) : h - max(0, dy), max(0, -dx) : w - max(0, dx)]
            out[max(0, dy) : h - max(0, -dy), max(0, dx) : w - max(0, -dx)] |= src
    return out


def shadow_boundary(exact: np.ndarray) -> np.ndarray:
    """Pixels whose exact visibility differs from a 4-neighbour's (NaN neighbours are ignored)."""
    lit = exact >= 0.5
    known = np.isfinite(exact)
    edge = np.zeros(exact.shape, bool)
    for axis in (0, 1):
        a = np.swapaxes(lit, 0, axis)
        k = np.swapaxes(known, 0, axis)
        e = np.swapaxes(edge, 0, axis)
        diff = (a[1:] != a[:-1]) & k[1:] & k[:-1]
        e[1:] |= diff
        e[:-1] |= diff
    return edge


def shadow_metrics(estimate: np.ndarray, exact: np.ndarray, mask: np.ndarray | None = None, band: int = 2) -> dict:
    """Mismatch figures of one light's visibility (H, W) against the exact one."""
    if mask is None:
        mask = np.isfinite(exact)
    mask = mask & np.isfinite(exact) & np.isfinite(estimate)
    wrong = (estimate >= 0.5) != (exact >= 0.5)
    near_edge = dilate(shadow_boundary(exact), band)
    interior = mask & ~near_edge
    n, ni = int(mask.sum()), int(interior.sum())
    return {
        "pixels": n,
        "interior_pixels": ni,
        "mismatch": float((wrong & mask).sum() / n) if n else 0.0,
        "interior_mismatch": float((wrong & interior).sum() / ni) if ni else 0.0,
        "shadowed_fraction": float(((exact < 0.5) & mask).sum() / n) if n else 0.0,
    }


def continuous_metrics(estimate: np.ndarray, reference: np.ndarray, mask: np.ndarray | None = None) -> dict:
    """Mean absolute error and Pearson correlation over ``mask`` (finite pixels of both)."""
    ok = np.isfinite(estimate) & np.isfinite(reference)
    if mask is not None:
        ok &= mask
    a, b = estimate[ok].astype(np.float64), reference[ok].astype(np.float64)
    if len(a) < 2:
        return {"pixels": int(len(a)), "mae": float("nan"), "correlation": float("nan")}
    sa, sb = a.std(), b.std()
    corr = float(((a - a.mean()) * (b - b.mean())).mean() / (sa * sb)) if sa > 0 and sb > 0 else float("nan")
    return {"pixels": int(len(a)), "mae": float(np.abs(a - b).mean()), "correlation": corr}


PENUMBRA = (0.02, 0.98)
"""A pixel is in the penumbra when its visibility lies strictly between these."""


def soft_shadow_metrics(estimate: np.ndarray, reference: np.ndarray, mask: np.ndarray | None = None) -> dict:
    """Soft-shadow error of one light's visibility (H, W) against fractional ray-cast visibility."""
    ok = np.isfinite(estimate) & np.isfinite(reference)
    if mask is not None:
        ok &= mask
    e, r = estimate[ok].astype(np.float64), reference[ok].astype(np.float64)
    lo, hi = PENUMBRA
    pen_ref = (r > lo) & (r < hi)
    pen_est = (e > lo) & (e < hi)
    n_ref = int(pen_ref.sum())
    return {
        "pixels": int(len(e)),
        "mae": float(np.abs(e - r).mean()) if len(e) else float("nan"),
        "penumbra_pixels": n_ref,
        "penumbra_mae": float(np.abs(e - r)[pen_ref].mean()) if n_ref else float("nan"),
        "penumbra_width_ratio": float(pen_est.sum() / n_ref) if n_ref else float("nan"),
    }
