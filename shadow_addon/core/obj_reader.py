"""Wavefront OBJ text -> vertex positions (and colours) and fan-triangulated faces, in numpy.

No trimesh (a stock Blender's Python does not have it) and no Python loop per vertex or
face: the file is normalised as one byte array (same length, so offsets and line numbers
survive), lines are classified by their first bytes, and the ``v`` and ``f`` lines are
gathered into two buffers that ``bytes.split`` and numpy turn into numbers.

Accepted (what real exporters write, and what Blender's own importer reads):

- any whitespace between tokens (spaces, tabs, several of them, trailing), LF, CRLF or CR
  line ends, a UTF-8 byte-order mark, UTF-16 text with a byte-order mark, ``\\`` line
  continuations;
- ``v x y z``, ``v x y z w`` (w ignored) and ``v x y z r g b`` (vertex colours, kept when
  every vertex has them);
- ``f`` with ``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn`` corners, positive or negative
  (relative) indices, any number of corners (n-gons are fanned from their first corner);
- ``vn``/``vt``/``vp`` anywhere; when every face corner names a ``vn`` (``v//vn``, ``v/vt/vn``),
  those normals shade the mesh (else the welded mesh's crease rule does),
  ``o``, ``g``, ``s``, ``usemtl``, ``mtllib`` (no other file is ever opened), comments.

Skipped with one warning line saying how many and where the first was: faces with fewer than
3 corners, ``l``/``p``/``curv``/``curv2``/``surf`` elements and other free-form geometry, lines of
unknown kind.

Refused with one line naming the line: a vertex with fewer than 3 coordinates, a token that
is not a number, a face index that is not a whole number, 0, or beyond the vertices the file
has, NaN, infinite or huge (beyond ``MAX_COORDINATE``) coordinates on a vertex a face uses.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

MAX_COORDINATE = 1e30
"""Coordinates of used vertices beyond this magnitude are refused (float32 on the GPU tops out
at 3.4e38, and the scene's normalisation squares distances)."""

SPACE, NEWLINE = 32, 10

# keywords that carry no surface for us: read silently
_SILENT = {b"vn", b"vt", b"vp", b"o", b"g", b"s", b"usemtl", b"mtllib", b"maplib", b"usemap", b"lod", b"mg"}
_SILENT |= {b"shadow_obj", b"trace_obj", b"bevel", b"c_interp", b"d_interp", b"ctech", b"stech", b"call", b"csh"}
# free-form and non-surface elements: skipped, and counted in the warning
_ELEMENTS = {b"l", b"p", b"curv", b"curv2", b"surf", b"cstype", b"deg", b"bmat", b"step", b"parm", b"trim"}
_ELEMENTS |= {b"hole", b"scrv", b"sp", b"end", b"con"}


_FACE_WORDS = ("face with fewer than 3 vertices", "faces with fewer than 3 vertices")
_UNKNOWN_WORDS = ("line of unknown kind", "lines of unknown kind")
_ELEMENT_WORDS = ("point, line, curve or surface element", "point, line, curve or surface elements")


class ObjError(ValueError):
    """The text is unusable; ``str()`` is one line (``line N: ...`` where a line is to blame)."""


@dataclass
class ObjData:
    positions: np.ndarray  # (V, 3) float64, every ``v`` line in file order
    triangles: np.ndarray  # (T, 3) int64 indices into positions
    colors: np.ndarray | None = None  # (V, 3) float64 when every vertex has r g b
    warnings: list[str] = field(default_factory=list)
    normals: np.ndarray | None = None  # (T, 3, 3) float64 unit corner normals when every corner names a ``vn``


def _line_text(raw: bytes, limit: int = 40) -> str:
    text = raw.decode("utf-8", errors="replace")
    text = " ".join("".join(ch if ch.isprintable() else "?" for ch in text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def decode(data: bytes) -> bytes:
    """The file's bytes as ASCII-compatible text bytes: UTF-16 re-encoded as UTF-8, a UTF-8 BOM blanked."""
    utf16 = None
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        utf16 = "utf-16"
    elif len(data) >= 4 and b"\0" in data[:4096]:
        head = data[:4096]
        if head[1::2].count(0) > 0.9 * (len(head) // 2):
            utf16 = "utf-16-le"
        elif head[0::2].count(0) > 0.9 * (len(head) // 2):
            utf16 = "utf-16-be"
    if utf16:
        try:
            data = data.decode(utf16).encode("utf-8")
        except UnicodeError:
            raise ObjError("looks like UTF-16 text but does not decode as UTF-16") from None
    if data.startswith(b"\xef\xbb\xbf"):
        data = b"   " + data[3:]  # same length: offsets stay put
    if b"\0" in data:
        raise ObjError("binary data, not a text OBJ file")
    if not data.strip():
        raise ObjError("file is empty")
    return data


def _normalise(data: bytes) -> np.ndarray:
    """One writable byte array: CR/CRLF -> LF, tabs -> spaces, continuations joined, final LF."""
    a = np.frombuffer(data, np.uint8).copy()
    cr = np.flatnonzero(a == 13)
    if len(cr):
        crlf = cr[(cr + 1 < len(a))]
        crlf = crlf[a[crlf + 1] == NEWLINE]
        a[crlf] = SPACE  # "\r\n" -> " \n"
        a[a == 13] = NEWLINE  # old Mac line ends
    a[(a == 9) | (a == 11) | (a == 12)] = SPACE
    if a[-1] != NEWLINE:
        a = np.append(a, np.uint8(NEWLINE))
    return a


def _join_continuations(a: np.ndarray) -> None:
    """``\\`` before the line end continues the line: blank both (same length).

    The buffer's final LF stays: a continuation on the last line continues into nothing (the
    line ends there), and every later step relies on the buffer ending with an LF."""
    if not (a == 92).any():
        return
    last = len(a) - 1
    for m in re.finditer(rb"\\ *\n", a.tobytes()):
        a[m.start() : min(m.end(), last)] = SPACE


def _tokens(buf: bytes, n_lines: int, split: bool = True) -> tuple[list[bytes] | None, np.ndarray, np.ndarray]:
    """Tokens of a buffer of ``n_lines`` LF-terminated lines: (tokens, per-line counts, token starts)."""
    b = np.frombuffer(buf, np.uint8)
    ws = (b == SPACE) | (b == NEWLINE)
    start = ~ws
    start[1:] &= ws[:-1]
    starts = np.flatnonzero(start)
    before = np.searchsorted(starts, np.flatnonzero(b == NEWLINE))  # tokens before each line end
    counts = np.diff(before, prepend=0)[:n_lines]
    if not split:
        return None, counts, starts
    tokens = buf.split()
    assert len(tokens) == len(starts)  # the same whitespace: space and LF only after _normalise
    return tokens, counts, starts


def _numbers(tokens: list[bytes]) -> tuple[np.ndarray, int]:
    """Tokens as float64; on failure ``(None, index of the first bad token)``."""
    try:
        return np.array(tokens, dtype=np.float64), -1
    except ValueError:
        pass
    lo, hi = 0, len(tokens)  # bisect to the first token numpy will not read
    while hi - lo > 1:
        mid = (lo + hi) // 2
        try:
            np.array(tokens[lo:mid], dtype=np.float64)
            lo = mid
        except ValueError:
            hi = mid
    return None, lo


def _gather(a: np.ndarray, line_starts: np.ndarray, line_ends: np.ndarray, mask: np.ndarray) -> bytes:
    """The lines where ``mask``, each with its LF, as one buffer."""
    if not mask.any():
        return b""
    byte_mask = np.repeat(mask, line_ends - line_starts + 1)
    return a[byte_mask].tobytes()


def _strip_after_slash(buf: bytes) -> bytes:
    """Keep each face corner's vertex index: drop everything from a token's first '/' to its end."""
    b = np.frombuffer(buf, np.uint8)
    slashes = np.flatnonzero(b == 47)
    if len(slashes) == 0:
        return buf
    ws = (b == SPACE) | (b == NEWLINE)
    ws_at = np.flatnonzero(ws)
    k = np.cumsum(ws.view(np.uint8), dtype=np.int32)[slashes]  # whitespace before each slash: equal within one token
    first = np.ones(len(slashes), bool)
    first[1:] = k[1:] != k[:-1]
    cut = slashes[first]
    stop = ws_at[k[first]]  # the whitespace that ends the token (the buffer ends with an LF)
    # keep, drop, keep, drop, ...: runs between 0, cut0, stop0, cut1, stop1, ..., the end
    bounds = np.empty(2 * len(cut) + 2, np.int64)
    bounds[0], bounds[-1] = 0, len(b)
    bounds[1:-1:2], bounds[2:-1:2] = cut, stop
    keep = np.repeat(np.arange(len(bounds) - 1) % 2 == 0, np.diff(bounds))
    return b[keep].tobytes()


def _index_text(k: float) -> str:
    return f"{k:.0f}" if abs(k) < 1e15 else f"{k:.3g}"


def _count_note(n: int, what: tuple[str, str], first_line: int) -> str:
    return f"{n} {what[0] if n == 1 else what[1]} (first at line {first_line})"


def parse(data: bytes) -> ObjData:
    """Parse OBJ text (bytes as read from the file); raises :class:`ObjError`."""
    a = _normalise(decode(data))
    orig_nl = np.flatnonzero(a == NEWLINE)
    _join_continuations(a)
    nl = np.flatnonzero(a == NEWLINE)
    starts = np.concatenate([[0], nl[:-1] + 1])
    line_no = np.searchsorted(orig_nl, starts) + 1 if len(nl) != len(orig_nl) else np.arange(1, len(nl) + 1)

    # first non-space byte of every line (indentation is rare: iterate only while some line has more)
    lead = starts.copy()
    more = np.flatnonzero(a[lead] == SPACE)
    while len(more):
        lead[more] += 1
        more = more[a[lead[more]] == SPACE]

    n = len(a)

    def at(k: int) -> np.ndarray:
        idx = np.minimum(lead + k, n - 1)
        return np.where(lead + k < nl, a[idx], SPACE)

    c0, c1 = a[lead], at(1)
    end1 = c1 == SPACE  # keyword of one character
    is_v = (c0 == ord("v")) & end1
    is_f = (c0 == ord("f")) & end1
    c2 = at(2)
    is_vn_vt = (c0 == ord("v")) & ((c1 == ord("n")) | (c1 == ord("t"))) & (c2 == SPACE)
    blank = (c0 == NEWLINE) | (c0 == ord("#"))
    other = np.flatnonzero(~(is_v | is_f | is_vn_vt | blank))

    warnings = []
    elements, unknown = [], []
    for i in other:  # o, g, s, usemtl, ...: usually few lines
        keyword = a[lead[i] : nl[i]].tobytes().split(b" ", 1)[0]
        if keyword in _SILENT:
            continue
        (elements if keyword in _ELEMENTS else unknown).append(i)

    positions, colors = _vertices(a, starts, nl, is_v, line_no)
    nv = len(positions)
    v_lines = np.flatnonzero(is_v)
    is_vn = is_vn_vt & (c1 == ord("n"))
    vn = _normals_of(a, starts, nl, is_vn) if is_vn.any() else None
    vn_lines = np.flatnonzero(is_vn) if vn is not None else None
    triangles, tri_faces, skipped, tri_normals = _faces(a, starts, nl, is_f, line_no, v_lines, nv, vn_lines)

    if skipped[0]:
        warnings.append(_count_note(skipped[0], _FACE_WORDS, skipped[1]))
    if elements:
        warnings.append(_count_note(len(elements), _ELEMENT_WORDS, line_no[elements[0]]))
    if unknown:
        warnings.append(_count_note(len(unknown), _UNKNOWN_WORDS, line_no[unknown[0]]))
    if len(triangles) == 0:
        why = f"; skipped {'; '.join(warnings)}" if warnings else ""
        raise ObjError("no faces" + why)

    used = np.unique(triangles)
    bad = ~np.all(np.isfinite(positions[used]), axis=1)
    if bad.any():
        v = used[np.argmax(bad)]
        raise ObjError(f"line {line_no[v_lines[v]]}: vertex has NaN or infinite coordinates")
    huge = np.abs(positions[used]).max(axis=1) > MAX_COORDINATE
    if huge.any():
        v = used[np.argmax(huge)]
        raise ObjError(
            f"line {line_no[v_lines[v]]}: vertex coordinate beyond {MAX_COORDINATE:g} "
            f"({np.abs(positions[v]).max():.3g}), too large to render"
        )
    out = ObjData(positions, triangles, colors)
    if tri_normals is not None:
        n = vn[tri_normals]
        length = np.linalg.norm(n, axis=-1, keepdims=True)
        # a zero normal anywhere (relative to the file's largest: normals need no unit length) -> the crease rule
        if len(length) and np.all(length > 1e-12 * length.max()):
            out.normals = n / length
    if warnings:
        out.warnings.append("skipped " + "; ".join(warnings))
    return out


def _vertices(a, starts, nl, is_v, line_no) -> tuple[np.ndarray, np.ndarray | None]:
    v_lines = np.flatnonzero(is_v)
    if len(v_lines) == 0:
        return np.zeros((0, 3)), None
    buf = _gather_keyword_blanked(a, starts, nl, is_v)  # only the numbers remain
    tokens, counts, _ = _tokens(buf, len(v_lines))
    few = np.flatnonzero(counts < 3)
    if len(few):
        i = v_lines[few[0]]
        text = _line_text(a[starts[i] : nl[i]].tobytes())
        k = int(counts[few[0]])
        raise ObjError(f"line {line_no[i]}: '{text}' has {k} coordinate{'s' if k != 1 else ''}, a vertex needs 3")
    values, bad = _numbers(tokens)
    first = np.cumsum(counts) - counts
    if values is None:
        line = v_lines[np.searchsorted(first, bad, side="right") - 1]
        raise ObjError(f"line {line_no[line]}: vertex coordinate '{_line_text(tokens[bad])}' is not a number")
    positions = values[first[:, None] + np.arange(3)]
    colors = None
    if np.all((counts == 6) | (counts == 7)):
        colors = values[first[:, None] + np.arange(3, 6)]
    return positions, colors


def _gather_keyword_blanked(a, starts, nl, mask, width: int = 1) -> bytes:
    """Gather the lines of ``mask`` with their keyword (``width`` characters) turned into spaces."""
    lines = np.flatnonzero(mask)
    lead = starts[lines].copy()
    more = np.flatnonzero(a[lead] == SPACE)
    while len(more):
        lead[more] += 1
        more = more[a[lead[more]] == SPACE]
    at = (lead[:, None] + np.arange(width)[None, :]).reshape(-1)
    saved = a[at].copy()
    a[at] = SPACE
    try:
        return _gather(a, starts, nl, mask)
    finally:
        a[at] = saved


def _normals_of(a, starts, nl, is_vn) -> np.ndarray | None:
    """Every ``vn`` line's (x, y, z), or None when one is malformed (normals are a shading hint:
    a broken one makes the mesh shade by the crease rule, it never refuses the file)."""
    buf = _gather_keyword_blanked(a, starts, nl, is_vn, width=2)
    tokens, counts, _ = _tokens(buf, int(is_vn.sum()))
    if not np.all(counts == 3):
        return None
    values, _bad = _numbers(tokens)
    if values is None or not np.all(np.isfinite(values)):
        return None
    return values.reshape(-1, 3)


def _corner_normal_indices(raw_tokens, kept_corner, corner_face, f_lines, vn_lines) -> np.ndarray | None:
    """The ``vn`` index of every kept face corner (``v//vn``, ``v/vt/vn``), 0-based; None unless all have one."""
    text = [raw_tokens[i].split(b"/", 2) for i in np.flatnonzero(kept_corner)]
    if not text or any(len(t) < 3 or not t[2] for t in text):
        return None
    try:
        n = np.array([t[2] for t in text], dtype=np.float64)
    except ValueError:
        return None
    before = np.searchsorted(vn_lines, f_lines)[corner_face]  # normals defined above each face line
    idx = np.where(n < 0, before + n, n - 1)
    if np.any((n == 0) | (np.floor(n) != n) | (idx < 0) | (idx >= len(vn_lines))):
        return None
    return idx.astype(np.int64)


def _faces(a, starts, nl, is_f, line_no, v_lines, nv, vn_lines=None):
    """Fan-triangulated faces: ``(triangles (T,3) int64, face of each triangle, (skipped, first line),
    normal indices (T,3) or None)``; normal indices only where ``vn_lines`` is given and every kept
    corner names a normal."""
    f_lines = np.flatnonzero(is_f)
    empty = (np.zeros((0, 3), np.int64), np.zeros(0, np.int64), (0, 0), None)
    if len(f_lines) == 0:
        return empty
    buf = _gather_keyword_blanked(a, starts, nl, is_f)
    _, counts_raw, tok_starts = _tokens(buf, len(f_lines), split=False)
    b = np.frombuffer(buf, np.uint8)
    # a corner must start with its vertex index
    bad_corner = np.flatnonzero(b[tok_starts] == 47)
    if len(bad_corner):
        line = f_lines[np.count_nonzero(b[: tok_starts[bad_corner[0]]] == NEWLINE)]
        word = buf[tok_starts[bad_corner[0]] :].split(None, 1)[0]
        raise ObjError(f"line {line_no[line]}: face corner '{_line_text(word)}' has no vertex index")
    raw_tokens = buf.split() if vn_lines is not None and b"/" in buf else None
    buf = _strip_after_slash(buf)
    tokens, counts, _ = _tokens(buf, len(f_lines))
    assert np.array_equal(counts, counts_raw)
    keep = counts >= 3
    skipped = np.flatnonzero(~keep)
    skip_note = (len(skipped), int(line_no[f_lines[skipped[0]]]) if len(skipped) else 0)
    values, bad = _numbers(tokens)
    face_of_corner = np.repeat(np.arange(len(f_lines)), counts)
    if values is None:
        f = face_of_corner[bad]
        if keep[f]:
            raise ObjError(f"line {line_no[f_lines[f]]}: face index '{_line_text(tokens[bad])}' is not a whole number")
        # a bad token on a skipped face: read the others, the face is skipped anyway
        values = np.array([_float_or_nan(t) for t in tokens]) if len(tokens) < 10_000_000 else None
        if values is None:  # pragma: no cover - only for absurd files
            raise ObjError(f"line {line_no[f_lines[f]]}: face index '{_line_text(tokens[bad])}' is not a number")
    kept_corner = keep[face_of_corner]
    v = values[kept_corner]
    corner_face = face_of_corner[kept_corner]
    whole = np.isfinite(v) & (np.floor(v) == v)
    if not whole.all():
        j = int(np.argmax(~whole))
        f = corner_face[j]
        word = tokens[np.flatnonzero(kept_corner)[j]]
        raise ObjError(f"line {line_no[f_lines[f]]}: face index '{_line_text(word)}' is not a whole number")
    before = np.searchsorted(v_lines, f_lines)  # vertices defined above each face line
    rel = v < 0
    limit = np.where(rel, before[corner_face], nv)
    idx = np.where(rel, before[corner_face] + np.maximum(v, -1e18), v - 1)
    bad = (v == 0) | (np.abs(v) > limit)
    if bad.any():
        j = int(np.argmax(bad))
        f, k = corner_face[j], v[j]
        where = f"line {line_no[f_lines[f]]}"
        if k == 0:
            raise ObjError(f"{where}: face refers to vertex 0, but OBJ counts vertices from 1")
        if k < 0:
            raise ObjError(
                f"{where}: face refers to vertex {_index_text(k)} (counted back), but only {before[f]} vertices "
                "come before it"
            )
        raise ObjError(f"{where}: face refers to vertex {_index_text(k)}, but the file has {nv} vertices")
    corners = idx.astype(np.int64)
    k = counts[keep]
    off = np.cumsum(k) - k
    ntri = k - 2
    face = np.repeat(np.arange(len(k)), ntri)
    j = np.arange(int(ntri.sum())) - np.repeat(np.cumsum(ntri) - ntri, ntri)
    base = off[face]
    tris = np.stack([corners[base], corners[base + j + 1], corners[base + j + 2]], axis=1)
    normals = None
    if raw_tokens is not None:
        nidx = _corner_normal_indices(raw_tokens, kept_corner, corner_face, f_lines, vn_lines)
        if nidx is not None:
            normals = np.stack([nidx[base], nidx[base + j + 1], nidx[base + j + 2]], axis=1)
    return tris, face, skip_note, normals


def _float_or_nan(token: bytes) -> float:
    try:
        return float(np.array([token], dtype=np.float64)[0])
    except ValueError:
        return float("nan")
