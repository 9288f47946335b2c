"""``--light`` and ``--camera`` spec text -> a :class:`~shadow_addon.core.scene.Light` / camera in the scene's frame.

``TYPE[:key=value...]`` and ``key=value[:key=value...]``, with the keys and defaults of
:data:`~shadow_addon.core.scene.LIGHT_PLACEMENT` / :data:`~shadow_addon.core.scene.CAMERA_PLACEMENT`; a bad
spec is an :class:`~shadow_addon.core.errors.InputError` naming it.  The command line and the sweep's render
processes read their specs here.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .scene import (
    CAMERA_PLACEMENT,
    LIGHT_PLACEMENT,
    LIGHT_TYPES,
    CameraSpec,
    Light,
    camera_from_placement,
    light_from_placement,
)


def _floats(text: str, n: int, what: str) -> list[float]:
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise InputError(f"{what} must be {n} comma-separated numbers, got {text!r}") from None
    if len(values) != n or not all(np.isfinite(values)) or max(abs(v) for v in values) > MAX_PLACEMENT:
        raise InputError(
            f"{what} must be {n} finite comma-separated numbers (within +-{MAX_PLACEMENT:g}), got {text!r}"
        )
    return values


MAX_PLACEMENT = 1e6
"""Largest distance (bounding radii) or coordinate (world units) a --light/--camera spec may give."""


def _spec_numbers(kv: dict[str, str], keys, what: str) -> dict[str, float]:
    """The numeric keys of a spec as finite floats, or an InputError in plain words."""
    out = {}
    for k in keys:
        if k not in kv:
            continue
        try:
            value = float(kv[k])
        except ValueError:
            raise InputError(f"{what}: {k} must be a number, got {kv[k]!r}") from None
        if not np.isfinite(value):
            raise InputError(f"{what}: {k} must be a finite number, got {kv[k]!r}")
        if abs(value) > MAX_PLACEMENT:
            raise InputError(f"{what}: {k} must be within +-{MAX_PLACEMENT:g}, got {kv[k]!r}")
        out[k] = value
    return out


def _keyvalues(text: str, what: str) -> dict[str, str]:
    out = {}
    for item in filter(None, text.split(":")):
        if "=" not in item:
            raise InputError(f"{what}: expected key=value, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


LIGHT_KEYS = tuple(k.key for k in LIGHT_PLACEMENT)


def parse_light(spec: str, center, radius) -> Light:
    """``TYPE[:key=value...]`` (see ``--help``) -> a :class:`Light` in the scene's frame."""
    type_, _, rest = spec.partition(":")
    type_ = type_.strip().lower()
    if type_ not in LIGHT_TYPES:
        raise InputError(f"--light {spec!r}: type must be one of {', '.join(LIGHT_TYPES)}")
    kv = _keyvalues(rest, f"--light {spec!r}")
    unknown = set(kv) - set(LIGHT_KEYS)
    if unknown:
        raise InputError(
            f"--light {spec!r}: unknown key(s) {', '.join(sorted(unknown))} (known: {', '.join(LIGHT_KEYS)})"
        )
    num = _spec_numbers(kv, [k for k in LIGHT_KEYS if k != "color"], f"--light {spec!r}")
    _check_light_size(type_, num, spec)
    kwargs = {k.arg or k.key: num[k.key] for k in LIGHT_PLACEMENT if k.key in num}  # the rest: LIGHT_DEFAULTS
    if "color" in kv:
        kwargs["color"] = _floats(kv["color"], 3, f"--light {spec!r} color")
    try:
        return light_from_placement(type_, np.asarray(center), radius, **kwargs)
    except (ValueError, OverflowError) as exc:
        raise InputError(f"--light {spec!r}: {exc}") from None


def _check_light_size(type_: str, num: dict, spec: str) -> None:
    """A light's size is never negative, and an area light has an area: refused, not clamped."""
    for key in ("radius", "size"):
        if num.get(key, 0.0) < 0:
            raise InputError(f"--light {spec!r}: {key} must be >= 0, got {num[key]:g}")
    if type_ == "area" and num.get("size", 0.0) <= 0:
        raise InputError(f"--light {spec!r}: an area light needs size > 0 (its side in bounding radii, e.g. size=0.4)")


CAMERA_KEYS = tuple(k.key for k in CAMERA_PLACEMENT)


def parse_camera(spec: str, center, radius) -> CameraSpec:
    kv = _keyvalues(spec, f"--camera {spec!r}")
    unknown = set(kv) - set(CAMERA_KEYS)
    if unknown:
        raise InputError(
            f"--camera {spec!r}: unknown key(s) {', '.join(sorted(unknown))} (known: {', '.join(CAMERA_KEYS)})"
        )
    kwargs = _spec_numbers(kv, ("elev", "azim", "dist", "fov"), f"--camera {spec!r}")
    if "pos" in kv:
        kwargs["pos"] = _floats(kv["pos"], 3, "--camera pos")
    if "target" in kv:
        if "pos" not in kv:
            raise InputError(f"--camera {spec!r}: target needs pos")
        kwargs["target"] = _floats(kv["target"], 3, "--camera target")
    try:
        return camera_from_placement(np.asarray(center), radius, **kwargs)
    except ValueError as exc:
        raise InputError(f"--camera {spec!r}: {exc}") from None
