"""The techniques a frame can run: one explicit list, read by the renderer, the CLI and the add-on.

Adding a technique is one module in :mod:`shadow_addon.passes`, one shader folder in
``gpu_shaders/`` and one entry in :data:`TECHNIQUES` below.  :func:`register` and
:func:`unregister` exist for code outside the package (tests, a studio's own technique)
that adds a class at run time; the CLI parser and the add-on's property groups are built
from :data:`REGISTRY` when they are made, so they see such a class too.
"""

from __future__ import annotations

from ..passes.shadow_map import ShadowMap
from ..passes.shadow_volume import ShadowVolume
from ..passes.ssao import SSAO

TECHNIQUES = (ShadowMap, ShadowVolume, SSAO)
"""Every technique of the toolkit, in the order the CLI lists their options."""

REGISTRY: dict[str, type] = {cls.name: cls for cls in TECHNIQUES}
"""Technique name -> class (what ``--technique`` and the add-on's enum choose from)."""


def register(cls) -> type:
    """Make an extra technique class known by its ``name`` (returns it: usable as a decorator)."""
    REGISTRY[cls.name] = cls
    return cls


def unregister(name: str) -> None:
    """Forget a technique added with :func:`register` (built-in ones stay)."""
    if name not in {c.name for c in TECHNIQUES}:
        REGISTRY.pop(name, None)


def parse_technique(spec: str) -> tuple[str, ...]:
    """``"none"`` -> ``()``; ``"ssao+shadow-map"`` -> ``("shadow-map", "ssao")`` (shadow first)."""
    if spec in ("", "none"):
        return ()
    names = tuple(dict.fromkeys(p.strip() for p in spec.split("+")))
    for n in names:
        if n not in REGISTRY:
            known = ", ".join(["none", *sorted(REGISTRY)])
            raise ValueError(f"unknown technique {n!r} (known: {known})")
    kinds = [REGISTRY[n].kind for n in names]
    if kinds.count("shadow") > 1 or kinds.count("ao") > 1:
        raise ValueError(f"technique {spec!r}: at most one shadow and one AO technique per frame")
    return tuple(sorted(names, key=lambda n: (REGISTRY[n].kind != "shadow", n)))


def technique_label(names: tuple[str, ...]) -> str:
    return "+".join(names) if names else "none"


def expand_all() -> list[tuple[str, ...]]:
    """What ``--technique all`` renders: every technique alone, then AO with each shadow technique."""
    shadows = sorted(n for n, c in REGISTRY.items() if c.kind == "shadow")
    aos = sorted(n for n, c in REGISTRY.items() if c.kind == "ao")
    combos = [(s,) for s in shadows] + [(a,) for a in aos]
    combos += [(s, a) for a in aos for s in shadows]
    return combos or [()]
