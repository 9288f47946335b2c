"""Values declared once (issue 21 items 2-3), read without Blender: light and camera placement keys, image sizes,
a technique's label and description, the optional progress bar."""

from __future__ import annotations

import io

import numpy as np
import pytest

from shadow_addon.core.errors import InputError
from shadow_addon.core.placement import parse_camera, parse_light
from shadow_addon.core.scene import CAMERA_DEFAULTS, LIGHT_DEFAULTS, LIGHT_PLACEMENT, Light, light_from_placement
from shadow_addon.core.view import parse_size


def test_light_defaults_are_the_placement_table():
    assert LIGHT_DEFAULTS["elev"] == 45 and LIGHT_DEFAULTS["azim"] == 30 and LIGHT_DEFAULTS["dist"] == 4
    assert LIGHT_DEFAULTS["angle"] == 60 and LIGHT_DEFAULTS["blend"] == 0.15
    assert CAMERA_DEFAULTS["fov"] == 40
    bare = parse_light("spot", np.zeros(3), 1.0)
    assert bare.spot_angle == pytest.approx(np.radians(LIGHT_DEFAULTS["angle"]))
    assert bare.spot_blend == pytest.approx(LIGHT_DEFAULTS["blend"])
    assert np.linalg.norm(bare.position) == pytest.approx(LIGHT_DEFAULTS["dist"])
    # the dataclass, a sidecar without the fields and the placement function agree
    assert Light("spot", (0, 0, 1), (0, 0, -1)).spot_blend == LIGHT_DEFAULTS["blend"]
    old = Light.from_dict({"type": "spot", "position": [0, 0, 1], "direction": [0, 0, -1]})
    assert old.spot_angle == pytest.approx(bare.spot_angle) and old.spot_blend == bare.spot_blend
    given = parse_light("spot:elev=10:angle=30:radius=0.2", np.zeros(3), 1.0)
    assert given.spot_angle == pytest.approx(np.radians(30)) and given.radius == pytest.approx(0.2)
    direct = light_from_placement("spot", np.zeros(3), 1.0, elev=10, angle=30, light_radius=0.2)
    np.testing.assert_allclose(given.position, direct.position)


def test_every_key_has_a_help_line_with_its_default():
    for key in LIGHT_PLACEMENT:
        text = key.describe()
        assert text.startswith(f"{key.key} (default ") and key.help in text


@pytest.mark.parametrize(
    "spec, words",
    [("spot:elevation=3", "unknown key"), ("spot:elev=x", "elev must be a number"), ("lamp", "type must be")],
)
def test_bad_light_specs_are_one_line(spec, words):
    with pytest.raises(InputError, match=words) as err:
        parse_light(spec, np.zeros(3), 1.0)
    assert "\n" not in str(err.value) and spec in str(err.value)


def test_camera_spec_uses_the_table():
    cam = parse_camera("fov=50", np.zeros(3), 1.0)
    assert cam.fov_y == pytest.approx(np.radians(50))
    with pytest.raises(InputError, match="target needs pos"):
        parse_camera("target=0,0,0", np.zeros(3), 1.0)


@pytest.mark.parametrize("text, size", [("640x480", (640, 480)), ("32X24", (32, 24)), ("1x1", (1, 1))])
def test_parse_size_reads_wxh(text, size):
    assert parse_size(text) == size


@pytest.mark.parametrize("text, words", [("axb", "look like"), ("0x10", "positive"), ("640", "look like")])
def test_parse_size_refuses_in_one_line(text, words):
    with pytest.raises(ValueError, match=words):
        parse_size(text)


def test_a_technique_without_label_or_description_gets_them_from_its_name_and_docstring():
    from shadow_addon.passes.technique import Technique

    class Toy(Technique):
        """Paints nothing at all.

        More words that stay out of the tooltip."""

        name = "toy-shadows"

    class Named(Technique):
        name = "named"
        label = "Named One"
        description = "Its own words"

    assert (Toy.label, Toy.description) == ("Toy Shadows", "Paints nothing at all")
    assert (Named.label, Named.description) == ("Named One", "Its own words")


def test_progress_draws_nothing_without_a_terminal(capsys):
    from shadow_addon.output.progress import Progress

    with Progress(3, stream=io.StringIO()) as bar:  # not a TTY: no bar, lines print plainly
        assert bar.bar is None
        bar.step("one")
        bar.write("a line")
    with Progress(3, quiet=True) as bar:
        bar.write("hidden")
    assert capsys.readouterr().out == "a line\n"
