"""Points on a light's shape: what soft shadows integrate over.

A light with a size shadows softly: a receiver sees a fraction of the light.  Both the
soft-shadow reference (``reference.oracle.Oracle.soft_visibility``: many rays per pixel) and
soft shadow volumes (``passes.shadow_volume`` with ``samples`` > 1: one volume per point)
sample the same shapes, as Blender defines them:

- point and spot lights: a sphere of ``radius``, seen as the disk across the direction to
  the receiver (a sphere's silhouette);
- sun: the cone of directions within ``atan(radius)`` (``radius`` is the tangent of the sun's
  angular radius);
- area lights: the square, rectangle, disk or ellipse of ``size`` in the light's plane.

The reference takes the R2 low-discrepancy sequence (good strata for any count) rotated per
pixel (Cranley-Patterson) with a hash, so neighbouring pixels do not share one pattern.  Soft
shadow volumes share one set of points for every pixel, so a penumbra is a staircase of N
steps; its error is how far the share of points on one side of a shadow edge is from the
share of the shape's area, for edges of every direction.  Vogel's golden-angle spiral (disks)
and the Fibonacci lattice (rectangles) keep that share close for every direction: measured
over random edges with 16 points, 0.029 (spiral) against 0.062 (R2 through the concentric
map) on the disk, 0.034 against 0.052 on the square.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .instances import box_corners

_PHI2 = 1.32471795724474602596  # the plastic number: R2 sequence constant
R2_STEP = np.array([1.0 / _PHI2, 1.0 / (_PHI2 * _PHI2)])


def r2_points(n: int) -> np.ndarray:
    """``n`` well-spread points in the unit square, (n, 2) (Roberts' R2 sequence)."""
    k = np.arange(n, dtype=np.float64)[:, None]
    return np.mod(0.5 + k * R2_STEP[None, :], 1.0)


def vogel_disk(n: int) -> np.ndarray:
    """``n`` points of Vogel's golden-angle spiral in the unit disk, (n, 2): even in every direction."""
    k = np.arange(n, dtype=np.float64)
    r = np.sqrt((k + 0.5) / n)
    theta = k * np.pi * (3.0 - np.sqrt(5.0))
    return np.stack([r * np.cos(theta), r * np.sin(theta)], axis=-1)


def fibonacci_square(n: int) -> np.ndarray:
    """``n`` points of the Fibonacci lattice in the unit square, (n, 2)."""
    k = np.arange(n, dtype=np.float64)
    return np.stack([(k + 0.5) / n, np.mod(k * 2.0 / (1.0 + np.sqrt(5.0)), 1.0)], axis=-1)


def concentric_disk(u: np.ndarray) -> np.ndarray:
    """Shirley's concentric map of (..., 2) points in the unit square to the unit disk (keeps strata)."""
    a = 2.0 * u[..., 0] - 1.0
    b = 2.0 * u[..., 1] - 1.0
    big_a = np.abs(a) > np.abs(b)
    safe_a = np.where(a == 0.0, 1.0, a)
    safe_b = np.where(b == 0.0, 1.0, b)
    r = np.where(big_a, a, b)
    phi = np.where(big_a, (np.pi / 4.0) * (b / safe_a), np.pi / 2.0 - (np.pi / 4.0) * (a / safe_b))
    r = np.where((a == 0.0) & (b == 0.0), 0.0, r)
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=-1)


def frame(axis: np.ndarray, tangent: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors across ``axis`` (..., 3); ``tangent`` fixes the first where given."""
    axis = np.asarray(axis, dtype=np.float64)
    if tangent is not None:
        t = np.broadcast_to(np.asarray(tangent, dtype=np.float64), axis.shape)
        t = t - np.sum(t * axis, axis=-1, keepdims=True) * axis
    else:
        helper = np.where(np.abs(axis[..., 2:3]) < 0.9, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
        t = np.cross(helper, axis)
    t = t / np.maximum(np.linalg.norm(t, axis=-1, keepdims=True), 1e-30)
    return t, np.cross(axis, t)


def has_size(light) -> bool:
    """Whether the light has an extent that softens its shadows."""
    if light.type == "area":
        return max(light.size) > 0.0
    return light.radius > 0.0


def shape_points(light, u: np.ndarray, towards: np.ndarray, disk: np.ndarray | None = None) -> np.ndarray:
    """Points on the light (or, for a sun, unit directions *towards* it) for (..., 2) numbers ``u``.

    ``towards`` (..., 3) are the receivers: a point or spot light's disk is turned to face each.
    Disk-shaped lights map ``u`` with the concentric map unless ``disk`` (..., 2) gives the
    points in the unit disk directly.
    """
    in_disk = disk if disk is not None else concentric_disk(u)
    if light.type == "sun":
        axis = -np.asarray(light.direction, dtype=np.float64)
        t, b = frame(axis)
        d = in_disk * light.radius
        dirs = axis + d[..., 0:1] * t + d[..., 1:2] * b
        return dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)
    centre = np.asarray(light.position, dtype=np.float64)
    if light.type == "area":
        normal = np.asarray(light.direction, dtype=np.float64)
        t, b = frame(normal, getattr(light, "tangent", None))
        w, h = light.size
        if light.shape in ("DISK", "ELLIPSE"):
            d = in_disk * np.array([w / 2.0, h / 2.0])
        else:
            d = (u - 0.5) * np.array([w, h])
        return centre + d[..., 0:1] * t + d[..., 1:2] * b
    to_light = centre - np.asarray(towards, dtype=np.float64)
    axis = to_light / np.maximum(np.linalg.norm(to_light, axis=-1, keepdims=True), 1e-30)
    t, b = frame(axis)
    d = in_disk * light.radius
    return centre + d[..., 0:1] * t + d[..., 1:2] * b


def sample_lights(light, n: int, towards: np.ndarray) -> list:
    """``n`` point-like copies of ``light`` spread over its shape, each casting alone (see the module
    docstring for the point sets).

    Spot cones, colours and energies stay as they are (the composite shades with the real
    light); only where the shadow is cast from moves.  ``towards`` is the scene's centre: a
    spherical light's disk faces it.  A light without a size gives itself ``n`` times."""
    if n <= 1 or not has_size(light):
        return [light] * max(n, 1)
    towards = np.broadcast_to(np.asarray(towards, np.float64), (n, 3))
    pts = shape_points(light, fibonacci_square(n), towards, disk=vogel_disk(n))
    if light.type == "sun":
        return [dataclasses.replace(light, direction=-p, radius=0.0) for p in pts]
    return [dataclasses.replace(light, position=p, radius=0.0) for p in pts]


def _box_distance(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Distance from ``p`` to the box ``lo``..``hi`` (0 inside it)."""
    return float(np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0.0)))


def penumbra_pixels(light, lo, hi, view) -> float:
    """A bound on how many pixels wide a penumbra of ``light`` is on screen, for casters and receivers in the
    world box ``lo``..``hi`` seen by ``view`` (``inf`` where none holds: the camera or a point light in the box).

    Penumbra width across a shadow edge, at a receiver a distance ``g`` behind the edge along the light:
    ``D g / d`` for a light of diameter ``D`` (an area light's diagonal) whose casters are at least ``d`` from
    it, ``2 tan(a) g`` for a sun of angular radius ``a``; ``g`` is at most the length of a light ray inside the
    box (per axis, the box's extent over the smallest share of that axis in a ray's direction).  On screen that
    is over the width of a pixel at the nearest point of the box (perspective) or of any pixel (orthographic).
    A receiver tilted away from the light stretches its penumbra by 1 / cos: the bound is per unit of that."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    extent = np.maximum(hi - lo, 0.0)
    p = view.proj_matrix
    per_unit = min(2.0 / max(abs(p[0, 0]) * view.width, 1e-30), 2.0 / max(abs(p[1, 1]) * view.height, 1e-30))
    if view.is_perspective:
        pixel = _box_distance(view.position, lo, hi) * per_unit
    else:
        pixel = per_unit
    if not pixel > 0.0:
        return float("inf")
    if light.type == "sun":
        d = np.abs(np.asarray(light.direction, np.float64))
        d = d / max(float(np.linalg.norm(d)), 1e-30)
        share = d
        diameter, near = 2.0 * light.radius, 1.0
    else:
        pos = np.asarray(light.position, np.float64)
        near = _box_distance(pos, lo, hi)
        if near <= 0.0:
            return float("inf")
        far = float(np.max(np.linalg.norm(box_corners(lo, hi) - pos, axis=1)))
        share = np.maximum(np.maximum(lo - pos, pos - hi), 0.0) / far  # least |direction| per axis of any ray
        diameter = float(np.hypot(*light.size)) if light.type == "area" else 2.0 * light.radius
    ray = float(np.linalg.norm(extent))
    for e, s in zip(extent, share):
        if s > 0.0:
            ray = min(ray, float(e) / float(s))
    return diameter * ray / near / pixel


def soft_sample_count(light, samples: int, lo, hi, view, hard_below: float) -> int:
    """Points to sample ``light`` with: ``samples``, or 1 (a hard shadow, one pass) for a light without a size
    or one whose :func:`penumbra_pixels` is under ``hard_below`` pixels: so thin a penumbra covers the centre of
    few pixels, where a hard edge is off by less than half.  Fewer samples for a penumbra a pixel or two wide
    would not do: each pixel inside it would take one of few levels (measured: 2 samples for a 1.7-pixel bound
    left the penumbra's mean error at 0.19 against 0.04 with 16).  ``hard_below`` 0: always ``samples``."""
    if samples <= 1 or not has_size(light):
        return 1
    if hard_below > 0.0 and penumbra_pixels(light, lo, hi, view) < hard_below:
        return 1
    return samples
