"""The overlay while a user works in a real Blender 4.3 window (scn_interaction.py): orbit, zoom, a window
resize, a second 3D view, Edit Mode and opening another .blend; every stop is checked on the screen."""

from __future__ import annotations

import pytest
from checks import LIT_UNCHANGED, assert_shadows_where_the_frame_says, shadow_errors

FRAMES = ["start", "orbit", "zoom", "resized", "split0", "split1", "loaded"]


@pytest.fixture(scope="module")
def run(blender):
    r = blender("scn_interaction.py", "interaction", timeout=420)
    r.assert_clean()  # Blender quit with exit 0 after all of it
    return r


@pytest.mark.parametrize("name", FRAMES)
def test_the_screen_shows_the_overlay_frame(run, name):
    assert_shadows_where_the_frame_says(run, name)


def test_orbit_and_zoom(run):
    rec = run.records
    assert rec["orbit_degrees"] > 5.0
    assert rec["orbit_navigate_renders"] >= 1, "the drag drew no reduced navigation frame"
    assert rec["orbit_full_renders"] >= 1, "the view was not refined after the drag"
    # each frame was rendered by the PRE_VIEW handler, before Blender's drawing, and only drawn by POST_VIEW
    assert rec["orbit_prepared"] >= rec["orbit_navigate_renders"], "POST_VIEW rendered frames PRE_VIEW did not"
    assert rec["orbit_factor_changed"] > 0.001, "the shadows did not follow the orbit"
    assert rec["zoom"][1] < 0.9 * rec["zoom"][0]


def test_resize_and_second_view(run):
    (w0, h0, vw0, vh0), (w1, h1, vw1, vh1) = run.records["resize"]
    assert (w1, h1) == (880, 560) and vw1 < vw0 and vh1 < vh0
    assert len(run.records["split_views"]) == 2


def test_open_another_blend_with_the_overlay_on(run):
    assert run.records["load_state_error"] is None
    assert run.records["loaded_vs_edit_moved"] is not None and run.records["loaded_vs_edit_moved"] < 0.01


def test_edit_mode_keeps_the_view_as_blender_draws_it(run):
    for name in ("edit", "edit_moved"):
        e = shadow_errors(run, name)
        assert e["lit_unchanged"] >= LIT_UNCHANGED, f"{name}: the overlay changed pixels it has no shadow on: {e}"
        assert e["shadow_p90"] <= 4.0, e


# in Edit Mode the evaluated mesh is Blender's edit-mesh wrapper (no polygons): bridge/sync reads it through
# to_mesh(), so the edited object keeps its shadow (this tier found it missing)


def test_edit_mode_keeps_the_edited_objects_shadow(run):
    assert shadow_errors(run, "edit")["shadow_fraction"] > 0.01


def test_edit_mode_edit_moves_the_shadow(run):
    assert run.records["edit_factor_changed"] > 0.001
