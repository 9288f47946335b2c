"""Shadow maps of lights large for their distance (issue 22): maps from points of the light's shape,
weighed per pixel, against the ray-traced soft reference (``Oracle.soft_visibility``).

The same light drawn from its centre alone (``light_samples`` 1: PCSS's one blocker average) is the
baseline the test holds the sampled maps against, so the test fails if the points stop paying."""

from __future__ import annotations

import pytest
from test_soft_shadows import _scene, _score

CASES = [
    ("stanford-bunny.obj", "area:elev=70:azim=30:dist=1.6:size=1.4"),
    ("spot.obj", "point:elev=60:azim=200:dist=1.5:radius=0.4"),
]


@pytest.mark.parametrize("mesh,light", CASES)
def test_large_lights_drawn_from_points_of_their_shape(renderer, mesh, light):
    scene = _scene(mesh, light)
    base = {"shadow-map": {"filter": "pcss", "light_samples": 1}}
    one_overall, one_penumbra, one = _score(renderer, scene, "shadow-map", base)
    overall, penumbra, frame = _score(renderer, scene, "shadow-map", {"shadow-map": {"filter": "pcss"}})
    print(
        f"\n{mesh} {light}: centre only MAE {one_penumbra['mae']:.3f} ({one_overall['mae']:.4f}), "
        f"{frame.info['shadow-map']['layers']} layers from points MAE {penumbra['mae']:.3f} ({overall['mae']:.4f})"
    )
    assert one.info["shadow-map"]["layouts"] == ["cube"] and frame.info["shadow-map"]["layouts"] == ["samples"]
    assert penumbra["mae"] < 0.8 * one_penumbra["mae"] and penumbra["mae"] <= 0.06
    assert overall["mae"] <= one_overall["mae"]
