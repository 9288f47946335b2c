"""Cascaded shadow maps for suns (plain numpy): splits of the view's depth range, one slot per cascade.

One orthographic map fitted to every caster spreads its texels evenly over the scene, but a
perspective view needs them where it looks from close by: on 49 meshes spread over a 60 m floor
a 2048 map has 3.4 cm texels, several per pixel near the camera.  A *cascade* is one slot (one
layer of the depth array, drawn by the depth pass like any other) that covers one range of view
depths:

1. **Range** (:func:`shadowed_depth_range`): the view depths where a shadow of the sun's casters
   can be seen, the view frustum clipped to the box of the casters and of their shadow on the
   scene's lowest plane (exact for the box: Sutherland-Hodgman clipping of its faces).
2. **Splits** (:func:`practical_splits`): the practical split scheme (Zhang et al. 2006), the
   mix ``lambda * log + (1 - lambda) * uniform`` of the logarithmic split (the same texel per pixel
   in every cascade) and the uniform one; ``cascade_lambda`` is the ``lambda``.
3. **Fit** (:func:`cascade_windows`): each cascade's window is the light-space bounds of its frustum
   slice, widened by the blend band before it, intersected with the casters' bounds (a receiver
   of the slice looks up its own light-space x, y, and only a caster there can shadow it), padded
   by the filter's margin, then **snapped**: the half-width rounded up to a step of
   :data:`SIZE_STEP` and the centre to whole texels, so a moving camera moves the texel grid by
   whole texels and changes its spacing only in steps (no shimmering edges).
4. **Decision**: cascades only where they pay, when the shadowed depth range's far / near exceeds
   :data:`MIN_DEPTH_RATIO` and the first cascade's texels are at least :data:`MIN_GAIN` times finer than the
   single map's; a mesh on its checker floor keeps its one map (and its pictures, to the bit).

The visibility pass picks the cascade by the pixel's view depth and blends into the next one
over the last ``cascade_blend`` share of a cascade's range (see ``visibility_lib.glsl``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MIN_DEPTH_RATIO = 8.0
"""Cascades only when the shadowed depth range's far / near exceeds this (a mesh seen whole: 1.5-4)."""
MIN_GAIN = 2.0
"""... and when the first cascade's texels are at least this many times finer than one map's."""
SIZE_STEP = 2.0**0.125
"""Cascade windows' half-widths are rounded up to a power of this (9 % steps)."""
MAX_CASCADES = 4
"""A light's cascades live in its ``LightSlots.faces_xy`` (four slot indices)."""


@dataclass
class Cascade:
    """The view depths one cascade covers: it is used up to ``end``, blended into the next over
    ``[end - band, end]``, ``band = blend * (end - previous end)`` (the first's previous end is 0:
    the shader computes the band from ``blend`` and the ends); ``eye_axis`` gives a world point's view
    depth, ``dot(xyz, p) + w``."""

    index: int
    start: float
    end: float
    band: float
    blend: float
    eye_axis: np.ndarray


def practical_splits(near: float, far: float, count: int, lam: float) -> np.ndarray:
    """The ``count + 1`` split depths of the practical scheme from ``near`` to ``far``."""
    i = np.arange(count + 1) / count
    log = near * (far / near) ** i
    uniform = near + (far - near) * i
    out = lam * log + (1.0 - lam) * uniform
    out[0], out[-1] = near, far
    return out


def _view_near_far(view) -> tuple[float, float, bool]:
    """The camera's clip range (positive view depths) and whether it is a perspective one."""
    p = np.asarray(view.proj_matrix, np.float64)
    if abs(p[3, 2]) > 0.5:  # perspective: m22 = (f + n) / (n - f), m23 = 2 f n / (n - f)
        a, b = p[2, 2], p[2, 3]
        return b / (a - 1.0), b / (a + 1.0), True
    a, b = p[2, 2], p[2, 3]  # orthographic: m22 = -2 / (f - n), m23 = -(f + n) / (f - n)
    return (b + 1.0) / a, (b - 1.0) / a, False


def frustum_corners(view, start: float, end: float) -> np.ndarray:
    """The 8 world corners of the view frustum between view depths ``start`` and ``end``."""
    inv = np.linalg.inv(np.asarray(view.proj_matrix, np.float64))
    ndc = np.array([[x, y, z, 1.0] for z in (-1.0, 1.0) for y in (-1.0, 1.0) for x in (-1.0, 1.0)])
    v = ndc @ inv.T
    v = v[:, :3] / v[:, 3:4]  # view space: 4 near corners, then 4 far ones
    n, f = v[:4], v[4:]
    dn, df = -n[:, 2:3], -f[:, 2:3]
    pts = [n + (f - n) * ((d - dn) / (df - dn)) for d in (start, end)]
    view_inv = np.linalg.inv(np.asarray(view.view_matrix, np.float64))
    local = np.vstack(pts)
    return local @ view_inv[:3, :3].T + view_inv[:3, 3]


def _clip_polygon(poly: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: the part of a convex polygon (k, 3) where ``plane . (p, 1) >= 0``."""
    if len(poly) == 0:
        return poly
    s = poly @ plane[:3] + plane[3]
    out = []
    for i in range(len(poly)):
        j = (i + 1) % len(poly)
        if s[i] >= 0.0:
            out.append(poly[i])
        if (s[i] >= 0.0) != (s[j] >= 0.0):
            t = s[i] / (s[i] - s[j])
            out.append(poly[i] + t * (poly[j] - poly[i]))
    return np.array(out).reshape(-1, 3)


def box_corners(lo, hi) -> np.ndarray:
    """The 8 corners (8, 3) of the axis-aligned box from ``lo`` to ``hi`` (x slowest, z fastest)."""
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])], np.float64)


_BOX_FACES = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3))
"""The faces of :func:`box_corners`' corners."""


def clipped_depths(view, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """View depths of the vertices of the view frustum clipped to the box ``lo..hi`` (empty: disjoint).

    The box's faces clipped by the frustum's six planes, and the frustum's corners inside the box:
    the vertices of the intersection, whose depths bound it."""
    vp = np.asarray(view.proj_matrix, np.float64) @ np.asarray(view.view_matrix, np.float64)
    planes = [vp[3] + vp[k // 2] * (1.0 if k % 2 == 0 else -1.0) for k in range(6)]  # w +- x, y, z >= 0
    corners = box_corners(lo, hi)
    pts = []
    for face in _BOX_FACES:
        poly = corners[list(face)]
        for plane in planes:
            poly = _clip_polygon(poly, plane)
        pts.append(poly)
    near, far, _ = _view_near_far(view)
    fr = frustum_corners(view, near, far)
    inside = np.all((fr >= lo - 1e-9) & (fr <= hi + 1e-9), axis=1)
    pts.append(fr[inside])
    every = np.vstack(pts)
    vm = np.asarray(view.view_matrix, np.float64)
    return -(every @ vm[2, :3] + vm[2, 3])


def shadowed_depth_range(view, light, casters: np.ndarray, receivers_lo, receivers_hi):
    """``(near, far)`` view depths where the sun's casters' shadows can be seen, or None.

    The box of the casters and of their parallel projection onto the plane through the scene's
    lowest point along the light (clamped to the scene's box) holds every shadow; the frustum
    clipped to it gives the range, clamped to the camera's own."""
    u = np.asarray(light.direction, np.float64)
    lo, hi = casters.min(axis=0), casters.max(axis=0)
    box = box_corners(lo, hi)
    world = box_corners(np.minimum(receivers_lo, lo), np.maximum(receivers_hi, hi))
    plane = float(np.max(world @ u))
    shadow = box + np.maximum(plane - box @ u, 0.0)[:, None] * u
    pts = np.vstack([box, shadow])
    region_lo = np.maximum(pts.min(axis=0), np.minimum(receivers_lo, lo))
    region_hi = np.minimum(pts.max(axis=0), np.maximum(receivers_hi, hi))
    depths = clipped_depths(view, region_lo, region_hi)
    if len(depths) == 0:
        return None
    cam_near, cam_far, _ = _view_near_far(view)
    near = max(float(depths.min()), cam_near)
    far = min(float(depths.max()), cam_far)
    return (near, far) if far > near else None


def _snapped_window(lo, hi, margin: int, size: int) -> tuple[float, float, float]:
    """Centre and half-width of a square window around ``lo..hi`` padded by ``margin`` texels, the
    half-width rounded up to a power of :data:`SIZE_STEP` and the centre to whole texels."""
    half = max(float(np.max(hi - lo)) / 2.0, 1e-9) * size / (size - 2.0 * margin - 2.0)
    half = SIZE_STEP ** math.ceil(math.log(half, SIZE_STEP))
    texel = 2.0 * half / size
    cx, cy = np.round((lo + hi) / 2.0 / texel) * texel
    return float(cx), float(cy), half


def cascade_windows(light, casters, receivers, size, margin, lview, view, settings) -> list | None:
    """The sun's cascades: ``[(left, right, bottom, top), Cascade]`` per cascade, windows in the sun's
    light view ``lview``, or None where one map does as well (see the module docstring's decision)."""
    count = min(int(settings.get("cascades", 1)), MAX_CASCADES)
    if count < 2 or view is None or len(casters) == 0:
        return None
    r_lo, r_hi = receivers.min(axis=0), receivers.max(axis=0)
    rng = shadowed_depth_range(view, light, casters, r_lo, r_hi)
    if rng is None or rng[1] / max(rng[0], 1e-9) < MIN_DEPTH_RATIO:
        return None
    splits = practical_splits(rng[0], rng[1], count, float(settings.get("cascade_lambda", 0.75)))
    blend = float(settings.get("cascade_blend", 0.1))
    v = casters @ lview[:3, :3].T + lview[:3, 3]
    c_lo, c_hi = v[:, :2].min(axis=0), v[:, :2].max(axis=0)
    cam_near, cam_far, _ = _view_near_far(view)
    vm = np.asarray(view.view_matrix, np.float64)
    eye_axis = -vm[2].copy()
    out = []
    ends = np.r_[0.0, splits[1:]]  # the band of cascade k: blend * (ends[k + 1] - ends[k])
    for k in range(count):
        band = blend * (ends[k + 1] - ends[k]) if k < count - 1 else 0.0
        start = cam_near if k == 0 else splits[k] - blend * (ends[k] - ends[k - 1])
        end = cam_far if k == count - 1 else splits[k + 1]
        sl = frustum_corners(view, start, end) @ lview[:3, :3].T + lview[:3, 3]
        lo, hi = np.maximum(sl[:, :2].min(axis=0), c_lo), np.minimum(sl[:, :2].max(axis=0), c_hi)
        if np.any(lo > hi):  # the slice holds no caster's x, y: a tiny window, every lookup lit
            lo = hi = np.maximum(np.minimum(sl[:, :2].mean(axis=0), c_hi), c_lo)
        cx, cy, half = _snapped_window(lo, hi, margin, size)
        window = (cx - half, cx + half, cy - half, cy + half)
        out.append((window, Cascade(k, float(splits[k]), float(splits[k + 1]), float(band), blend, eye_axis)))
    single = max(float(np.max(c_hi - c_lo)) / 2.0, 1e-9) * size / (size - 2.0 * margin)
    if single / ((out[0][0][1] - out[0][0][0]) / 2.0) < MIN_GAIN:
        return None
    return out
