"""``core.settings.Setting``: each kind's checks, plain Python values back, bad declarations refused (no Blender)."""

from __future__ import annotations

import pytest

from shadow_addon.core.settings import Setting


@pytest.mark.parametrize(
    "setting, value, words",
    [
        (Setting("n", 3, "a count", min=1, max=9), 0, "n must be an integer from 1 to 9"),
        (Setting("n", 3, "a count", min=1, max=9), 2.5, "must be an integer"),
        (Setting("n", 3, "a count", min=1, max=9), True, "must be an integer"),
        (Setting("x", 0.5, "a size", min=0.0, min_exclusive=True), 0.0, "x must be above 0"),
        (Setting("x", 0.5, "a size"), float("inf"), "finite number"),
        (Setting("c", "a", "a choice", choices=("a", "b")), "z", "c must be one of a, b"),
        (Setting("b", False, "a switch"), "no", "b must be true or false"),
        (Setting("l", None, "per light", kind="int_list", min=2, max=4), "22", "must be a list"),
        (Setting("l", None, "per light", kind="int_list", min=2, max=4), [2, 5], "entries must be integers from 2"),
    ],
)
def test_each_kind_checks_its_values(setting, value, words):
    with pytest.raises(ValueError, match=words) as err:
        setting.check(value, "t")
    assert str(err.value).startswith("t: ") and "\n" not in str(err.value)


def test_values_come_back_in_plain_python_types():
    import numpy as np

    assert (
        Setting("n", 3, "a count").check(np.int64(4), "t") == 4
        and type(Setting("n", 3, "c").check(np.int64(4), "t")) is int
    )
    assert Setting("l", None, "per light", kind="int_list").check((1, None), "t") == [1, None]
    assert Setting("b", False, "a switch").check(np.bool_(True), "t") is True


def test_a_bad_declaration_fails_when_it_is_made():
    with pytest.raises(TypeError, match="not one of its choices"):
        Setting("c", "z", "a choice", choices=("a", "b"))
    with pytest.raises(TypeError, match="say its kind"):
        Setting("l", None, "no kind")
