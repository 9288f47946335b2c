"""The sidebar in a real Blender 4.3 window (scn_sidebar.py): N opens it, a click on the tab strip opens the
Shadows tab, and Add Demo Scene, undo/redo, Live Overlay on and off and the technique menu work when clicked."""

from __future__ import annotations

import numpy as np


def test_sidebar_buttons_work_when_clicked(blender):
    run = blender("scn_sidebar.py", "sidebar", timeout=300)
    run.assert_clean()
    rec = run.records
    assert rec["tab_clicks"][-1][1] == "Shadows"
    assert rec["added"] == 6, rec["objects_after_demo"]  # dodecahedron, floor, 3 lights, camera
    assert not any(n.startswith("ShadowTK") for n in rec["objects_after_undo"])
    assert rec["technique"] == ["shadow-map", "shadow-volume"]
    # the overlay drew: its shot differs from the same view before the click, only where it darkens
    img_off, meta = run.shot("demo")
    img_on, _ = run.shot("overlay_on")
    x, y, w, h = meta["views"][0]
    top = meta["window"][3] - (y + h)
    sx = meta["sidebar"][0][0]  # the sidebar overlaps the view's right part
    off = img_off[top + 70 : top + h - 20, x + 70 : sx].astype(int)
    on = img_on[top + 70 : top + h - 20, x + 70 : sx].astype(int)
    darker = (on.sum(axis=2) < off.sum(axis=2) - 15).mean()
    brighter = (on.sum(axis=2) > off.sum(axis=2) + 15).mean()
    assert darker > 0.01, f"Live Overlay on darkened {100 * darker:.2f} % of the view"
    assert brighter < 0.002, f"Live Overlay on brightened {100 * brighter:.2f} % of the view"
    img_back, _ = run.shot("overlay_off")
    back = img_back[top + 70 : top + h - 20, x + 70 : sx].astype(int)
    assert (np.abs(back - off).max(axis=2) > 15).mean() < 0.002, "Live Overlay off left shadows on the view"
