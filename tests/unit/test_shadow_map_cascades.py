"""Sun cascades' planning in plain numpy: the practical splits, the clipped depth range, the fit and its
texel snapping (``shadow_addon.passes.shadow_map.cascades``)."""

from __future__ import annotations

import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from shadow_addon.core.scene import Light, spherical  # noqa: E402
from shadow_addon.core.view import View, look_at, perspective  # noqa: E402
from shadow_addon.passes.shadow_map import cascades  # noqa: E402

SETTINGS = {"cascades": 4, "cascade_lambda": 0.75, "cascade_blend": 0.1}


def _view(eye, target, near=0.02, far=120.0):
    return View(640, 480, look_at(eye, target), perspective(np.radians(50.0), 640 / 480, near, far))


def _field():
    """Casters: 49 unit boxes' corners on a 48 m grid; receivers: a 60 m floor's box."""
    xs = np.arange(7) * 8.0 - 24.0
    centres = np.array([[x, y, 0.0] for x in xs for y in xs])
    corners = cascades.box_corners(np.array([-0.5, -0.5, 0.0]), np.array([0.5, 0.5, 1.4]))
    casters = (centres[:, None, :] + corners[None]).reshape(-1, 3)
    receivers = cascades.box_corners(np.array([-30.0, -30.0, 0.0]), np.array([30.0, 30.0, 1.4]))
    return casters, receivers


def test_practical_splits_mix_log_and_uniform():
    s = cascades.practical_splits(1.0, 100.0, 4, 1.0)
    assert np.allclose(s, [1.0, 100**0.25, 10.0, 100**0.75, 100.0])
    u = cascades.practical_splits(1.0, 100.0, 4, 0.0)
    assert np.allclose(u, [1.0, 25.75, 50.5, 75.25, 100.0])
    m = cascades.practical_splits(1.0, 100.0, 4, 0.75)
    assert np.allclose(m, 0.75 * s + 0.25 * u) and np.all(np.diff(m) > 0)


def test_depth_range_is_the_view_clipped_to_the_shadows():
    """The frustum clipped to a box: the range of depths where the box is seen, not the camera's."""
    view = _view((0.0, -10.0, 0.5), (0.0, 0.0, 0.5))
    d = cascades.clipped_depths(view, np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, 1.0]))
    assert np.isclose(d.min(), 9.0) and np.isclose(d.max(), 11.0)
    behind = cascades.clipped_depths(view, np.array([-1.0, -30.0, 0.0]), np.array([1.0, -20.0, 1.0]))
    assert len(behind) == 0


def test_a_large_field_gets_cascades_and_a_small_one_does_not():
    casters, receivers = _field()
    sun = Light("sun", np.zeros(3), -spherical(30.0, 35.0))
    lview = look_at(casters.mean(axis=0), casters.mean(axis=0) + sun.direction)
    view = _view((-28.0, -28.0, 2.0), (-18.0, -18.0, 0.0))
    out = cascades.cascade_windows(sun, casters, receivers, 2048, 18, lview, view, SETTINGS)
    assert out is not None and len(out) == 4
    widths = [w[1] - w[0] for w, _ in out]
    assert widths == sorted(widths) and widths[0] < widths[-1] / 4
    ends = [c.end for _, c in out]
    assert ends == sorted(ends) and all(c.band >= 0 for _, c in out)
    # a mesh seen whole from 5 m: far / near of its shadow's depths is small, one map
    small = cascades.box_corners(np.array([-0.7, -0.7, 0.0]), np.array([0.7, 0.7, 1.4]))
    floor = cascades.box_corners(np.array([-5.0, -5.0, 0.0]), np.array([5.0, 5.0, 1.4]))
    close = _view((3.0, -3.0, 2.5), (0.0, 0.0, 0.7))
    assert cascades.cascade_windows(sun, small, floor, 2048, 18, lview, close, SETTINGS) is None
    assert cascades.cascade_windows(sun, casters, receivers, 2048, 18, lview, view, {"cascades": 1}) is None


def test_windows_move_by_whole_texels_with_the_camera():
    """A camera moved by a few centimetres: each cascade keeps its texel size and its window moves by
    whole texels, so the texel grid in the world stays where it was (no shimmering edges)."""
    casters, receivers = _field()
    sun = Light("sun", np.zeros(3), -spherical(30.0, 35.0))
    lview = look_at(casters.mean(axis=0), casters.mean(axis=0) + sun.direction)
    a = cascades.cascade_windows(
        sun, casters, receivers, 2048, 18, lview, _view((-28.0, -28.0, 2.0), (-18, -18, 0)), SETTINGS
    )
    b = cascades.cascade_windows(
        sun, casters, receivers, 2048, 18, lview, _view((-27.97, -28.0, 2.0), (-18, -18, 0)), SETTINGS
    )
    same = 0
    for (wa, _), (wb, _) in zip(a, b):
        texel = (wa[1] - wa[0]) / 2048
        if np.isclose(wb[1] - wb[0], wa[1] - wa[0]):
            same += 1
            shift = (wb[0] - wa[0]) / texel
            assert abs(shift - round(shift)) < 1e-6, shift
    assert same >= 3


def test_a_large_light_is_drawn_from_points_of_its_shape():
    """An area light 1.6 m above small casters: cube faces from 6 points of its square, each slot
    knowing its point; a flat floor under it is left out; the same light far away keeps one map set."""
    from shadow_addon.passes.shadow_map import slots

    area = Light("area", np.array([0.0, 0.0, 1.6]), np.array([0.0, 0.0, -1.0]), shape="SQUARE", size=(1.4, 1.4))
    area.radius = 0.7
    ball = cascades.box_corners(np.array([-0.45, -0.45, 0.0]), np.array([0.45, 0.45, 0.9]))
    receivers = cascades.box_corners(np.array([-5.0, -5.0, 0.0]), np.array([5.0, 5.0, 1.6]))
    out = slots.sample_slots(area, ball, receivers, 1024, 18, 1.0, 6)
    assert out is not None and 6 <= len(out) <= 36
    points = {id(s.sample) for s in out}
    assert len(points) == 6
    for s in out:
        assert np.allclose(s.sample.position[2], 1.6) and np.max(np.abs(s.sample.position[:2])) <= 0.7 + 1e-9
        assert s.perspective and 0 <= s.face < 6
    floor = np.array([[-5.0, -5.0, 0.0], [5.0, -5.0, 0.0], [5.0, 5.0, 0.0], [-5.0, 5.0, 0.0]])
    assert slots._plane_faces(floor, area) and not slots._plane_faces(ball, area)
    far = Light("area", np.array([0.0, 0.0, 20.0]), np.array([0.0, 0.0, -1.0]), shape="SQUARE", size=(1.4, 1.4))
    far.radius = 0.7
    assert slots.sample_slots(far, ball, receivers, 1024, 18, 1.0, 6) is None
    assert slots.sample_slots(area, ball, receivers, 1024, 18, 1.0, 1) is None
