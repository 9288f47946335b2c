"""Welding relative to the mesh's size (issue 26, item 3): the bunny at scale 1e-12, 1e-6, 1 and 1e6 keeps its
triangles, its manifold report and its picture (a fixed absolute 1e-9 refused it at 1e-12 and collapsed 2,551 of
its triangles at 1e-6)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import asset, png16

from shadow_addon import cli
from shadow_addon.core.mesh import load_obj, weld, weld_tolerance
from shadow_addon.core.obj_reader import parse

SCALES = (1e-12, 1e-6, 1.0, 1e6)


@pytest.fixture(scope="module")
def scaled_bunnies(tmp_path_factory):
    """The bunny's OBJ text with its vertices multiplied by each scale (17 digits: nothing lost in the text)."""
    obj = parse(open(asset("stanford-bunny.obj"), "rb").read())
    faces = "\n".join("f " + " ".join(row) for row in (obj.triangles + 1).astype(str).tolist())
    folder = tmp_path_factory.mktemp("scaled")
    paths = {}
    for s in SCALES:
        rows = np.char.mod("%.17g", obj.positions * s).tolist()
        path = folder / f"bunny_{s:g}.obj".replace("+", "")
        path.write_text("\n".join("v " + " ".join(r) for r in rows) + "\n" + faces + "\n")
        paths[s] = str(path)
    return paths


def test_welding_and_report_do_not_depend_on_scale(scaled_bunnies):
    reports = {s: load_obj(p)[0].report.as_dict() for s, p in scaled_bunnies.items()}
    base = reports[1.0]
    assert base["triangles"] == 69451 and base["degenerate_triangles"] == 0
    for s, r in reports.items():
        assert r == base, s


def test_tolerance_follows_the_bounding_box():
    pts = np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 0.0], [0.0, 1.0, 0.5]])
    assert weld_tolerance(pts) == pytest.approx(2e-9)
    assert weld_tolerance(pts * 1e-12) == pytest.approx(2e-21)
    assert weld_tolerance(pts[:1]) is None and weld_tolerance(np.zeros((4, 3))) is None
    # two vertices 1e-10 of the size apart weld, 1e-7 apart do not, at any scale
    for s in SCALES:
        p = np.concatenate([pts, pts[:1] + [1e-10, 0, 0], pts[:1] + [1e-7, 0, 0]]) * s
        welded, _ = weld(p, [[0, 1, 2]])
        assert len(welded) == 4, s


def test_scaled_bunnies_render_the_same_picture(scaled_bunnies, tmp_path, gpu_ready):
    pictures = {}
    for s, path in scaled_bunnies.items():
        out = tmp_path / f"{s:g}"
        argv = ["-o", path, "--technique", "shadow-volume", "--size", "160x120", "--out", str(out), "--quiet"]
        assert cli.main(argv) == 0
        stem = path.rsplit("/", 1)[-1][: -len(".obj")]
        pictures[s] = png16(str(out / f"{stem}_shadow-volume.png"))
    base = pictures[1.0]
    for s, img in pictures.items():
        differ = np.any(np.abs(img - base) > 2, axis=-1)
        assert np.count_nonzero(differ) <= 2, (s, int(np.count_nonzero(differ)))
