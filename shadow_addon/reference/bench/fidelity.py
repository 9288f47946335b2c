"""The ground truth a benchmark scores against: exact shadows and ray-traced AO from the oracle, at the radius
SSAO renders with."""

from __future__ import annotations

import numpy as np

from ...core.scene import light_mask
from ...render import registry as technique_registry


def ao_radius() -> float:
    """The AO radius the references use: SSAO's declared default (world units), what the timed frames render."""
    return float(technique_registry.REGISTRY["ssao"].defaults["radius"])


def references(renderer, scene, view, ao_radius: float) -> dict:
    """What the peer tables score against: the bare frame's surface, light 0's exact visibility and mask,
    and ray-traced AO (64 rays) on a seeded subset of 2000 surface pixels."""
    from ..oracle import Oracle

    frame = renderer.render(scene, view, "none", passes=True)
    pos, nor = frame.passes["position"], frame.passes["normal"]
    oracle = Oracle(scene)
    rows_px = np.argwhere(np.all(np.isfinite(pos), axis=-1))
    subset = rows_px[np.random.default_rng(0).permutation(len(rows_px))[:2000]]
    return {
        "exact": oracle.shadow_visibility(pos, nor, scene.lights[0]),
        "mask": light_mask(scene.lights[0], pos, nor),
        "ao": oracle.ambient_occlusion(pos, nor, ao_radius, rays=64, pixels=subset),
    }
