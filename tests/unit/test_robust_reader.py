"""Reader robustness (issue 26, item 1): boundary inputs end in the reader's one-line error or a mesh, never
another exception (plain numpy: no Blender)."""

from __future__ import annotations

import random

import pytest

from shadow_addon.core.obj_reader import ObjError, parse

TRI = b"v 0 0 0\nv 1 0 0\nv 0 1 0\n"


@pytest.mark.parametrize(
    "data, triangles",
    [
        (TRI + b"f 1 2 3 \\", [[0, 1, 2]]),  # a continuation on the last line, no final LF
        (TRI + b"f 1 2 3 \\\n", [[0, 1, 2]]),  # ... with its LF
        (TRI + b"f 1 2 3\n\\", [[0, 1, 2]]),  # a lone backslash as the last line
        (TRI + b"f 1 2 \\\n3\n", [[0, 1, 2]]),  # a continuation in the middle still joins
        (TRI + b"f 1 2 3 \\  \r\n", [[0, 1, 2]]),
    ],
)
def test_trailing_continuations_read(data, triangles):
    assert parse(data).triangles.tolist() == triangles


@pytest.mark.parametrize(
    "data",
    [
        TRI + b"f 1 2 \\",  # the case: the face loses its last corner
        b"\\",
        b"\\\n",
        b" \\ ",
        b"\\\r\n\\\r\n",
    ],
)
def test_trailing_continuations_refused_in_one_line(data):
    with pytest.raises(ObjError) as exc:
        parse(data)
    assert "\n" not in str(exc.value)


def test_random_boundary_texts_raise_only_the_readers_error():
    """Short texts of OBJ's own tokens and separators (the boundary cases a mutated file rarely reaches)."""
    alphabet = [b"v", b"f", b"vn", b"vt", b" ", b"\n", b"\r", b"\t", b"\\", b"/", b"1", b"2", b"3", b"-1", b"0"]
    alphabet += [b"#", b"1e400", b"nan", b".", b"\xef\xbb\xbf", b"\xff\xfe", b"\0", b"l", b"\x0b", b"\xa0", b"\r\n"]
    alphabet += [b"f 1 2 3", b"v 0 0 0", b"v 1 0 0\n", b"vn 0 0 1\n", b"f 1//1 2//1 3//1\n", b"1/1/1", b"//"]
    rng = random.Random(26)
    outcomes = set()
    for _ in range(3000):
        data = b"".join(rng.choice(alphabet) for _ in range(rng.randrange(1, 30)))
        try:
            parse(data)
            outcomes.add("mesh")
        except ObjError as exc:
            assert "\n" not in str(exc), (data, str(exc))
            outcomes.add("refused")
    assert "refused" in outcomes
