"""The OBJ reader (issue 14, items 1-2): what real exporters write is read, the rest refused in one line."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
from conftest import asset

from shadow_addon.core.mesh import MeshError, load_obj
from shadow_addon.core.obj_reader import ObjError, parse

TETRA_V = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
TETRA_F = [[1, 3, 2], [1, 2, 4], [1, 4, 3], [2, 3, 4]]
TETRA = TETRA_V + "".join(f"f {a} {b} {c}\n" for a, b, c in TETRA_F)
EXPECTED = (np.array(TETRA_F) - 1).tolist()


def tris(data) -> list:
    return parse(data if isinstance(data, bytes) else data.encode()).triangles.tolist()


@pytest.mark.parametrize(
    "variant",
    [
        TETRA.replace(" ", "\t"),
        TETRA.replace(" ", "   "),
        TETRA.replace(" ", " \t "),
        TETRA.replace("\n", "  \n"),  # trailing spaces
        TETRA.replace("\n", "\t\n"),
        "  " + TETRA.replace("\n", "\n\t "),  # indented lines
        TETRA.replace("\n", "\r\n"),
        TETRA.replace("\n", "\r"),
        TETRA.rstrip("\n"),  # no final line end
        "\ufeff" + TETRA,  # UTF-8 byte-order mark
        TETRA.replace("v ", "v  ").replace("f 1 2 4", "f 1 \\\n2 4"),  # a continued line
        "# exported\nmtllib scene.mtl\no tetra\ng group\ns 1\nusemtl red\n" + TETRA,
        TETRA.replace("v 0 0 0\n", "v 0 0 0 1.0\n"),  # x y z w
    ],
    ids=[
        "tabs",
        "spaces",
        "mixed",
        "trailing",
        "trailing-tab",
        "indent",
        "crlf",
        "cr",
        "no-eol",
        "bom",
        "cont",
        "meta",
        "w",
    ],
)
def test_whitespace_line_ends_and_metadata(variant):
    assert tris(variant) == EXPECTED


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le", "utf-16-be"])
def test_utf16_text(encoding):
    assert tris(TETRA.encode(encoding)) == EXPECTED


@pytest.mark.parametrize(
    "corner",
    ["{i}", "{i}/1", "{i}//1", "{i}/1/1", "{r}", "{r}/-1/-1", "{r}//-1"],
    ids=["v", "v/vt", "v//vn", "v/vt/vn", "negative", "negative/vt/vn", "negative//vn"],
)
def test_every_face_syntax(corner):
    lines = ["vn 0 0 1", "vt 0.5 0.5", TETRA_V.strip()]  # vn / vt before the vertices, in any order
    for face in TETRA_F:
        lines.append("f " + " ".join(corner.format(i=i, r=i - 5) for i in face))
    lines.insert(3, "vt 1 1")
    assert tris("\n".join(lines) + "\n") == EXPECTED


def test_negative_indices_count_back_from_the_face():
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 5 5 5\nv 6 5 5\nv 5 6 5\nf -3 -2 -1\n"
    assert tris(text) == [[0, 1, 2], [3, 4, 5]]


def test_ngons_fan_from_their_first_corner():
    text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv -1 0.5 0\nf 1 2 3 4 5\n"
    assert tris(text) == [[0, 1, 2], [0, 2, 3], [0, 3, 4]]


def test_vertex_colours_are_kept_when_every_vertex_has_one(tmp_path):
    text = "".join(f"v {x} {y} {z} {x} 0.5 {z}\n" for x, y, z in ((0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)))
    p = tmp_path / "rgb.obj"
    p.write_text(text + "f 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    mesh, _ = load_obj(str(p))
    assert mesh.colors is not None and mesh.colors.shape == (4, 3)
    np.testing.assert_allclose(mesh.colors[:, 1], ((0.5 + 0.055) / 1.055) ** 2.4)  # sRGB in the file, linear here
    np.testing.assert_allclose(mesh.colors[:, 0], mesh.positions[:, 0])  # each colour stays with its vertex
    p.write_text(text.replace(" 0 0.5 0\n", "\n", 1) + "f 1 2 3\n")  # one vertex without: no colours
    assert load_obj(str(p))[0].colors is None
    assert load_obj(asset("suzanne.obj"))[0].colors is None


def test_skipped_content_is_one_warning_line(tmp_path):
    body = TETRA + "f 1 2\nf 3\nl 1 2\np 1\ncurv 0 1 1 2\nsurf 0 1 0 1 1 2\nwhatever 1 2 3\n"
    p = tmp_path / "skips.obj"
    p.write_text(body)
    mesh, _ = load_obj(str(p))
    assert mesh.triangles.shape == (4, 3)
    assert mesh.warnings == [
        "skipped 2 faces with fewer than 3 vertices (first at line 9); "
        "4 point, line, curve or surface elements (first at line 11); 1 line of unknown kind (first at line 15)"
    ]
    assert load_obj(asset("teapot.obj"))[0].warnings == []


def test_mtllib_opens_no_other_file(tmp_path):
    p = tmp_path / "m.obj"
    p.write_text(f"mtllib {tmp_path / 'missing.mtl'}\nmtllib /dev/zero\nusemtl x\n" + TETRA)
    assert load_obj(str(p))[0].triangles.shape == (4, 3)


@pytest.mark.parametrize(
    "text, message",
    [
        ("v 0 0 0\nv 1 2\nv 0 1 0\nf 1 2 3\n", "line 2: 'v 1 2' has 2 coordinates, a vertex needs 3"),
        ("v 0 0 0\nv\nv 0 1 0\nf 1 2 3\n", "line 2: 'v' has 0 coordinates, a vertex needs 3"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1.5 2.5 3.5\n", "line 4: face index '1.5' is not a whole number"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", "line 4: face index 'x' is not a whole number"),
        (
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 40000\n",
            "line 4: face refers to vertex 40000, but the file has 3 vertices",
        ),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "line 4: face refers to vertex 0, but OBJ counts vertices from 1"),
        (
            "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n",
            "line 3: face refers to vertex -3 (counted back), but only 2 vertices come before it",
        ),
        ("v 0 0 0\nv 1 zz 0\nv 0 1 0\nf 1 2 3\n", "line 2: vertex coordinate 'zz' is not a number"),
        ("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "line 2: vertex has NaN or infinite coordinates"),
        ("v 0 0 0\nv 1e999 0 0\nv 0 1 0\nf 1 2 3\n", "line 2: vertex has NaN or infinite coordinates"),
        ("v 0 0 0\nv 1e308 0 0\nv 0 1 0\nf 1 2 3\n", "line 2: vertex coordinate beyond 1e+30"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf /1 2 3\n", "line 4: face corner '/1' has no vertex index"),
        ("v 0 0 0\nv 1 0 0\nf 1 2\n", "no faces; skipped 1 face with fewer than 3 vertices (first at line 3)"),
        ("# only a comment\n", "no faces"),
        ("\n \n\t\n", "file is empty"),
        ("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "every face is degenerate"),
        ("v 0 0 0\n\\\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n", "line 6: face refers to vertex 9"),  # numbering
    ],
)
def test_refusals_name_the_line_in_plain_words(tmp_path, text, message):
    p = tmp_path / "bad.obj"
    p.write_bytes(text.encode())
    with pytest.raises(MeshError) as info:
        load_obj(str(p))
    msg = str(info.value)
    assert msg.startswith(f"{p}: ") and message in msg and "\n" not in msg, msg
    for python_text in ("Error", "numpy", "reshape", "invalid literal", "Traceback"):
        assert python_text not in msg


def test_unused_bad_vertices_do_not_matter():
    assert tris("v nan nan nan\n" + TETRA.replace("f 1 ", "f 2 ").replace(" 1\n", " 2\n")) != []


def test_long_lines_are_shortened_in_messages(tmp_path):
    p = tmp_path / "long.obj"
    p.write_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 " + b"\x01" * 5000 + b" 0\nf 1 2 3\n")
    with pytest.raises(MeshError) as info:
        load_obj(str(p))
    assert len(str(info.value)) < 200 and "line 4" in str(info.value)


def test_size_cap_refuses_before_reading(tmp_path):
    p = tmp_path / "big.obj"
    p.write_text(TETRA)
    n = len(TETRA)
    with pytest.raises(MeshError, match=rf"is {n} bytes; OBJ files above {n - 1} bytes are refused"):
        load_obj(str(p), max_bytes=n - 1)
    assert load_obj(str(p), max_bytes=n)[0].triangles.shape == (4, 3)
    from shadow_addon.core import mesh

    assert mesh.MAX_OBJ_BYTES == 2_000_000_000


def test_hostile_files(tmp_path):
    fifo = tmp_path / "fifo.obj"
    os.mkfifo(fifo)
    start = time.perf_counter()
    with pytest.raises(MeshError, match="is a FIFO, not an OBJ file"):
        load_obj(str(fifo))  # refused from its type: opening it would block for ever
    assert time.perf_counter() - start < 5
    loop = tmp_path / "loop.obj"
    os.symlink(loop, loop)
    with pytest.raises(MeshError, match="cannot read"):
        load_obj(str(loop))
    dangling = tmp_path / "dangling.obj"
    os.symlink(tmp_path / "nowhere.obj", dangling)
    with pytest.raises(MeshError, match="no such file"):
        load_obj(str(dangling))
    empty = tmp_path / "empty.obj"
    empty.write_bytes(b"")
    with pytest.raises(MeshError, match="file is empty"):
        load_obj(str(empty))
    with pytest.raises(MeshError, match="is a directory"):
        load_obj(str(tmp_path))
    with pytest.raises(MeshError, match="is a character device"):
        load_obj("/dev/zero")


def test_unreadable_file(tmp_path):
    p = tmp_path / "secret.obj"
    p.write_text(TETRA)
    os.chmod(p, 0)
    if os.geteuid() == 0:  # root reads it anyway: then it simply loads
        assert load_obj(str(p))[0].triangles.shape == (4, 3)
    else:
        with pytest.raises(MeshError, match="cannot read"):
            load_obj(str(p))


def test_reader_matches_the_asset_counts_for_every_shipped_mesh():
    """Each shipped mesh read with CRLF ends, tabs and v/vt/vn corners gives the same triangles."""
    for name in ("dodecahedron.obj", "suzanne.obj", "teapot.obj", "spot.obj"):
        with open(asset(name), "rb") as fh:
            data = fh.read()
        plain = parse(data)
        lines = []
        for ln in data.split(b"\n"):
            if ln.startswith(b"f "):
                ln = b"f " + b" ".join(t.split(b"/")[0] + b"/1/1" for t in ln.split()[1:])
            elif ln.startswith(b"vt"):
                continue
            lines.append(ln.replace(b" ", b"\t"))
        mangled = parse(b"vt 0 0\r\nvn 0 0 1\r\n" + b"\r\n".join(lines))
        assert np.array_equal(plain.triangles, mangled.triangles), name
        np.testing.assert_array_equal(plain.positions, mangled.positions)


def test_large_file_loads_fast(tmp_path):
    """A 200k-triangle file with v//vn corners: vectorised (a Python loop per face would take seconds)."""
    from shadow_addon.core.synthetic import sphere_for

    m = sphere_for(200_000)
    p = tmp_path / "sphere.obj"
    corners = np.repeat(m.triangles + 1, 2, axis=1)
    text = ("v %.6f %.6f %.6f\n" * len(m.positions)) % tuple(m.positions.ravel())  # one C-level format each:
    text += ("vn %.4f %.4f %.4f\n" * len(m.vertex_normals)) % tuple(m.vertex_normals.ravel())  # np.savetxt
    text += ("f %d//%d %d//%d %d//%d\n" * len(corners)) % tuple(corners.ravel().tolist())  # loops per row
    p.write_bytes(text.encode())
    start = time.perf_counter()
    mesh, _ = load_obj(str(p))
    elapsed = time.perf_counter() - start
    assert len(mesh.triangles) == len(m.triangles) and mesh.report.closed
    assert elapsed < 6.0, f"{elapsed:.2f} s"


def test_parse_error_type_is_a_value_error():
    with pytest.raises(ObjError):
        parse(b"v 1 2\nf 1 2 3\n")
    assert issubclass(ObjError, ValueError)


def test_file_normals_shade_the_mesh_when_every_corner_names_one(tmp_path):
    """``f v//vn`` and ``f v/vt/vn`` corners (relative indices too) give the mesh its corner normals."""
    p = tmp_path / "vn.obj"
    p.write_text(
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 2\nvn 0.6 0 0.8\nf 1//1 2//2 3//2\nf 1/1/1 3/1/2 -3/1/-2\n"
    )
    mesh, _ = load_obj(str(p))
    assert mesh.normals is not None and mesh.normals.shape == (2, 3, 3)
    np.testing.assert_allclose(mesh.normals[0], [[0, 0, 1], [0.6, 0, 0.8], [0.6, 0, 0.8]], atol=1e-6)
    np.testing.assert_allclose(mesh.corner_normals[1], [[0, 0, 1], [0.6, 0, 0.8], [0, 0, 1]], atol=1e-6)
    # one corner without a normal, a normal index out of range: the crease rule shades it, the file still loads
    for faces in ("f 1//1 2//2 3\nf 1 3 4\n", "f 1//1 2//2 3//9\n"):
        p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nvn 0 0 1\n" + faces)
        mesh, _ = load_obj(str(p))
        assert mesh.normals is None and len(mesh.triangles) >= 1
    assert load_obj(asset("suzanne.obj"))[0].normals is not None  # Blender's export writes every corner's vn
