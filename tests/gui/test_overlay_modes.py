"""The Live Overlay's two modes over Solid and Material Preview, and Rendered shading through the toolkit's
engine, in a real Blender 4.3 window (scn_overlay.py), checked on the screen's pixels against the overlay's own
frame (the renderer the offscreen tests hold to the ray-traced oracle)."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest
from checks import INNER, assert_shadows_where_the_frame_says, axis_lines, orange, view_crop

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
README_IMAGE = os.path.join(REPO, "docs", "images", "real-window.png")


@pytest.fixture(scope="module")
def run(blender):
    r = blender("scn_overlay.py", "overlay", timeout=480)
    r.assert_clean()
    return r


@pytest.mark.parametrize("shading, p90, lit", [("SOLID", 4.0, 0.98), ("MATERIAL", 8.0, 0.97)])
def test_shadows_over_blender_darkens_where_the_factor_says(run, shading, p90, lit):
    assert_shadows_where_the_frame_says(run, f"{shading}_SHADOWS", p90, lit)


@pytest.mark.parametrize("shading", ["SOLID", "MATERIAL"])
def test_shadows_over_blender_keeps_outlines_and_grid(run, shading):
    plain, shot = view_crop(run, f"{shading}_SHADOWS_plain"), view_crop(run, f"{shading}_SHADOWS")
    n_plain, n_shot = int(orange(plain).sum()), int(orange(shot).sum())
    assert n_plain > 100, f"no selection outline in the plain {shading} view ({n_plain} pixels)"
    assert abs(n_shot - n_plain) <= 0.05 * n_plain, f"outline pixels {n_plain} -> {n_shot} under the overlay"
    a_plain, a_shot = int(axis_lines(plain).sum()), int(axis_lines(shot).sum())
    assert a_plain > 200, f"no grid axis lines in the plain {shading} view ({a_plain} pixels)"
    assert abs(a_shot - a_plain) <= 0.05 * a_plain, f"grid axis pixels {a_plain} -> {a_shot} under the overlay"


@pytest.mark.parametrize("shading", ["SOLID", "MATERIAL"])
def test_replace_shows_the_toolkit_picture(run, shading):
    shot = view_crop(run, f"{shading}_REPLACE")[INNER]
    picture = np.load(f"{run.out}/{shading}_REPLACE.npy")[..., :3].astype(np.float64)[INNER]
    diff = np.abs(shot - picture).max(axis=2)
    assert (diff <= 4).mean() >= 0.98, f"Replace differs from the toolkit's picture: {np.percentile(diff, [50, 99])}"
    plain = view_crop(run, f"{shading}_SHADOWS_plain")[INNER]
    assert (np.abs(shot - plain).max(axis=2) > 8).mean() > 0.05, "Replace looks like Blender's own view"


def test_rendered_shading_draws_the_engine_frame_under_blender_overlays(run):
    assert run.records["engine_key_in_views"], "Rendered shading did not go through the engine's view_draw"
    bare = view_crop(run, "RENDERED_bare")[INNER]
    picture = np.load(f"{run.out}/SOLID_REPLACE.npy")[..., :3].astype(np.float64)[INNER]  # same view, sRGB
    diff = np.abs(bare - picture).max(axis=2)
    assert (diff <= 4).mean() >= 0.98, f"Rendered shading differs from the picture: {np.percentile(diff, [50, 99])}"
    outline = int(orange(view_crop(run, "RENDERED")[INNER]).sum())
    assert outline > 30, f"Blender's selection outline is missing over Rendered shading ({outline} pixels)"
    assert orange(view_crop(run, "RENDERED_bare")[INNER]).sum() < 5, "the bare Rendered view has an outline"


def test_readme_screenshot(run):
    """The README's picture of the real window (copied into docs/ when SHADOW_GUI_README=1)."""
    small = f"{run.out}/readme_small.png"
    assert os.path.getsize(small) < 300_000
    img, meta = run.shot("readme")
    x, y, w, h = meta["sidebar"][0]
    assert w > 150, "the sidebar is not open in the README screenshot"
    if os.environ.get("SHADOW_GUI_README") == "1":
        os.makedirs(os.path.dirname(README_IMAGE), exist_ok=True)
        shutil.copy(small, README_IMAGE)
