"""lightshape.penumbra_pixels: a bound on a penumbra's width on screen, never below the real width.

The real widths are worked out by similar triangles for an edge over a floor, seen from straight above by an
orthographic camera (one world unit is a known number of pixels) and by a perspective one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shadow_addon.core.lightshape import penumbra_pixels, soft_sample_count
from shadow_addon.core.scene import Light
from shadow_addon.core.view import View

LO, HI = np.array([-5.0, -5.0, 0.0]), np.array([5.0, 5.0, 1.0])  # casters up to 1 unit over a 10 x 10 floor


def _top_view(width=200, height=200, ortho_half=5.0, perspective=False, height_above=20.0):
    """A camera over the box looking straight down; orthographic: ortho_half units from centre to edge."""
    view = np.eye(4)
    view[2, 3] = -height_above  # world z = height_above -> view z = 0, looking down -z
    if perspective:
        f = 1.0 / math.tan(math.radians(20.0))
        n, fa = 0.1, 100.0
        proj = np.array(
            [[f, 0, 0, 0], [0, f, 0, 0], [0, 0, (fa + n) / (n - fa), 2 * fa * n / (n - fa)], [0, 0, -1, 0]], float
        )
    else:
        proj = np.diag([1.0 / ortho_half, 1.0 / ortho_half, -0.01, 1.0])
    return View(width, height, view, proj)


def test_point_light_bound_holds_the_real_penumbra():
    # a sphere light of radius r at height H over an edge at height h: penumbra D h / (H - h) on the floor
    r, big_h = 0.2, 8.0
    light = Light("point", np.array([0.0, 0.0, big_h]), np.array([0.0, 0.0, -1.0]), radius=r)
    view = _top_view()
    real_world = 2 * r * 1.0 / (big_h - 1.0)
    real_px = real_world / (10.0 / 200)  # orthographic: 10 units over 200 pixels
    bound = penumbra_pixels(light, LO, HI, view)
    assert bound >= real_px
    assert bound < 50 * real_px  # a bound, not a give-up


def test_sun_bound_holds_the_real_penumbra_and_tiny_suns_take_one_sample():
    tan_a = math.tan(math.radians(0.263))  # Blender's default sun: 0.526 degrees across
    sun = Light("sun", np.zeros(3), np.array([0.3, 0.0, -1.0]) / math.hypot(0.3, 1.0), radius=tan_a)
    view = _top_view()
    real_px = 2 * tan_a * 1.0 / (10.0 / 200)  # an edge 1 unit over the floor, straight down
    bound = penumbra_pixels(sun, LO, HI, view)
    assert real_px <= bound < 0.5
    assert soft_sample_count(sun, 16, LO, HI, view, 0.5) == 1
    assert soft_sample_count(sun, 16, LO, HI, view, 0.0) == 16  # 0: every sample
    wide = Light("sun", np.zeros(3), sun.direction, radius=math.tan(math.radians(2.0)))  # 1.5 pixels straight down
    assert soft_sample_count(wide, 16, LO, HI, view, 0.5) == 16


def test_perspective_pixels_are_those_of_the_nearest_point():
    light = Light("point", np.array([0.0, 0.0, 8.0]), np.array([0.0, 0.0, -1.0]), radius=0.2)
    near, far = _top_view(perspective=True, height_above=6.0), _top_view(perspective=True, height_above=40.0)
    assert penumbra_pixels(light, LO, HI, near) > penumbra_pixels(light, LO, HI, far)
    # the box's top is 5 units from the near camera: a pixel there is 5 * 2 tan(20 deg) / 200 units
    real_px = (2 * 0.2 * 1.0 / 7.0) / (5.0 * 2 * math.tan(math.radians(20.0)) / 200)
    assert penumbra_pixels(light, LO, HI, near) >= real_px


@pytest.mark.parametrize("where", ["light", "camera"])
def test_inside_the_box_no_bound_holds(where):
    pos = np.array([0.0, 0.0, 0.5]) if where == "light" else np.array([0.0, 0.0, 8.0])
    light = Light("point", pos, np.array([0.0, 0.0, -1.0]), radius=0.1)
    view = _top_view(perspective=True, height_above=0.5 if where == "camera" else 20.0)
    assert penumbra_pixels(light, LO, HI, view) == float("inf")
    assert soft_sample_count(light, 12, LO, HI, view, 0.5) == 12


def test_area_light_uses_its_diagonal_and_a_light_without_size_one_sample():
    area = Light(
        "area", np.array([0.0, 0.0, 6.0]), np.array([0.0, 0.0, -1.0]), size=(3.0, 4.0), tangent=np.array([1.0, 0, 0])
    )
    view = _top_view()
    real_px = 5.0 * 1.0 / 5.0 / (10.0 / 200)  # diagonal 5, edge 1 over the floor, light 5 over the edge
    assert penumbra_pixels(area, LO, HI, view) >= real_px
    point = Light("point", np.array([0.0, 0.0, 6.0]), np.array([0.0, 0.0, -1.0]))
    assert soft_sample_count(point, 16, LO, HI, view, 0.5) == 1
