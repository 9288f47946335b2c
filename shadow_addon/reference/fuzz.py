"""Seeded OBJ fuzzing: mutated real meshes and hostile files, and the check that each renders or is refused.

``cases(seed, count, meshes)`` yields ``Case`` objects (a name, the file's bytes or a special
file kind); ``make_file`` puts one on disk; ``run_cases`` renders each through the command
line's own ``main`` (one file per call, then all of them in one call) and returns the
anomalies: a traceback or any exit code other than 0 and 2, an exit 2 whose stderr is not
exactly one line naming the file, a render without its PNG and sidecar, a leftover temporary
file, a case that runs past its time limit (``time_limit`` seconds, :data:`CASE_SECONDS` by
default: a hang is an anomaly, not a long wait), or a multi-file run whose outputs differ from
the single-file runs.  Besides mutated real meshes, two generated kinds stress what is slow in
the passes rather than in the reader: an open surface with one huge hole (``big_hole``: the
shadow maps cap holes) and a flat grid (``flat_grid``); ``cases(..., large=True)`` makes them
huge (what ``scripts/fuzz.py --large`` runs), the default keeps them moderate for the suite.
``scripts/fuzz.py`` runs many; the test suite runs a fixed sample.
"""

from __future__ import annotations

import contextlib
import io
import os
import random
import re
import signal
import threading
import time
import traceback
from dataclasses import dataclass

import numpy as np

SPECIAL_KINDS = ("directory", "fifo", "symlink-loop", "dangling-symlink", "empty", "unreadable", "device")
SMALL_MAPS = ["--sm-size", "512"]  # mutated meshes can be triangle soup: keep the shadow maps' fill cheap
CASE_SECONDS = 120.0
"""Default time limit of one case (one ``render.py`` call at 16x12): past it the case is an anomaly."""

SIZES = {"hole": (500, 1000, 2000), "polygon": (1000, 2000), "grid": (50, 100, 150)}
"""Boundary vertices of ``big_hole``, corners of ``big_polygon`` and cells per side of ``flat_grid``:
moderate, for the suite (the shadow maps cap holes by ear clipping, about quadratic in the rim)."""
LARGE_SIZES = {"hole": (20_000, 100_000), "polygon": (10_000, 100_000), "grid": (400, 500)}
"""The same for ``cases(..., large=True)``: the sizes users' scans and CAD exports reach."""


@dataclass
class Case:
    name: str
    data: bytes | None = None  # None for a special file
    special: str | None = None
    technique: str = "none"
    kind: str = ""
    suffix: str = ".obj"  # the file's extension: other mesh formats go through trimesh (fuzz_formats)


# -- mutations ------------------------------------------------------------------------------------


def _lines(data: bytes) -> list[bytes]:
    return data.split(b"\n")


def _split_mesh(data: bytes):
    lines = _lines(data)
    v = [ln for ln in lines if ln.startswith(b"v ")]
    f = [ln for ln in lines if ln.startswith(b"f ")]
    return lines, v, f


def _face_indices(line: bytes) -> list[int]:
    return [int(tok.split(b"/")[0]) for tok in line.split()[1:]]


def m_truncate(rng, data):
    return data[: rng.randrange(0, len(data) + 1)]


def m_splice(rng, data):
    pos = rng.randrange(0, len(data) + 1)
    junk = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))
    return data[:pos] + junk + data[pos:]


def m_delete_bytes(rng, data):
    a = rng.randrange(0, len(data))
    return data[:a] + data[a + rng.randrange(1, 200) :]


def m_bad_index(rng, data):
    lines, _, f = _split_mesh(data)
    idx = [i for i, ln in enumerate(lines) if ln.startswith(b"f ")]
    i = rng.choice(idx)
    toks = lines[i].split()
    k = rng.randrange(1, len(toks))
    nv = sum(1 for ln in lines if ln.startswith(b"v "))
    value = rng.choice([0, -1, -(nv + 1), nv + 1, 10**9, 10**30, -(10**30), 2**31, 2**63, nv])
    if rng.random() < 0.2:
        value = rng.choice(["1.5", "nan", "inf", "-0", "1e3", "0x10", "+2"])
    toks[k] = str(value).encode()
    lines[i] = b" ".join(toks)
    return b"\n".join(lines)


def m_bad_coordinate(rng, data):
    lines = _lines(data)
    idx = [i for i, ln in enumerate(lines) if ln.startswith(b"v ")]
    for _ in range(rng.randrange(1, 4)):
        i = rng.choice(idx)
        toks = lines[i].split()
        toks[rng.randrange(1, len(toks))] = rng.choice(
            [b"nan", b"inf", b"-inf", b"1e308", b"-1e308", b"1e38", b"1e30", b"1e-320", b"-0", b"1e20", b"abc", b""]
        )
        lines[i] = b" ".join(toks)
    return b"\n".join(lines)


def m_zero_extent(rng, data):
    lines = _lines(data)
    return b"\n".join(b"v 1 2 3" if ln.startswith(b"v ") else ln for ln in lines)


def m_flat(rng, data):
    lines = _lines(data)
    axis = rng.randrange(3)
    out = []
    for ln in lines:
        if ln.startswith(b"v "):
            toks = ln.split()
            toks[1 + axis] = b"0"
            ln = b" ".join(toks)
        out.append(ln)
    return b"\n".join(out)


def m_big_polygon(rng, data, sizes=None):
    """One n-gon (fanned by the reader: a flat-ish disc whose rim is one hole of n vertices)."""
    n = rng.choice((sizes or SIZES)["polygon"])
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    r = 1.0 + 0.3 * np.sin(7 * t) * rng.random()
    pts = np.stack([r * np.cos(t), r * np.sin(t), 0.1 * np.sin(3 * t)], 1)
    body = "\n".join(f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in pts)
    face = "f " + " ".join(str(i + 1) for i in range(n))
    return (body + "\n" + face + "\n").encode()


def m_shuffle(rng, data):
    lines = _lines(data)
    rng.shuffle(lines)
    return b"\n".join(lines)


def m_utf16(rng, data):
    enc = rng.choice(["utf-16", "utf-16-le", "utf-16-be"])
    return data.decode("latin-1").encode(enc)


def m_face_syntax(rng, data):
    """Rewrite every face in one of OBJ's corner syntaxes, with vt/vn lines, positive or negative indices."""
    lines, v, _ = _split_mesh(data)
    nv = len(v)
    style = rng.choice(["v", "v/vt", "v//vn", "v/vt/vn", "neg", "neg/vt/vn"])
    out = [b"vt 0 0", b"vn 0 0 1"] if rng.random() < 0.5 else []
    seen = 0
    for ln in lines:
        if ln.startswith(b"v "):
            seen += 1
        if ln.startswith((b"vt ", b"vn ")):
            continue
        if ln.startswith(b"f "):
            idx = _face_indices(ln)
            idx = [i if i > 0 else nv + i + 1 for i in idx]
            if style.startswith("neg"):
                toks = [str(i - seen - 1) for i in idx]
            else:
                toks = [str(i) for i in idx]
            suffix = {"v": "", "v/vt": "/1", "v//vn": "//1", "v/vt/vn": "/1/1", "neg": "", "neg/vt/vn": "/-1/-1"}[style]
            ln = ("f " + " ".join(t + suffix for t in toks)).encode()
        out.append(ln)
    if not out[:1] or not out[0].startswith(b"vt"):
        out = [b"vt 0 0", b"vn 0 0 1", *out]
    return b"\n".join(out)


def m_whitespace(rng, data):
    lines = _lines(data)
    eol = rng.choice([b"\n", b"\r\n", b"\r"])
    out = []
    for ln in lines:
        if rng.random() < 0.5:
            ln = re.sub(rb" ", rng.choice([b"\t", b"  ", b" \t "]), ln)
        if rng.random() < 0.3:
            ln = ln + rng.choice([b" ", b"\t", b"   "])
        if rng.random() < 0.05 and b" " in ln:
            a, b = ln.split(b" ", 1)
            ln = a + b" \\" + eol + b"  " + b
        out.append(ln)
    body = eol.join(out)
    return (b"\xef\xbb\xbf" if rng.random() < 0.5 else b"") + body


def m_extras(rng, data):
    """Vertex colours or w, and the elements a reader must skip."""
    lines = _lines(data)
    mode = rng.choice(["rgb", "w", "elements", "short-faces"])
    out = []
    for ln in lines:
        if ln.startswith(b"v ") and mode == "rgb":
            ln = ln + b" %.3f %.3f %.3f" % (rng.random(), rng.random(), rng.random())
        elif ln.startswith(b"v ") and mode == "w":
            ln = ln + b" 1.0"
        out.append(ln)
        if mode == "elements" and rng.random() < 0.05:
            out.append(
                rng.choice([b"l 1 2", b"p 1", b"curv 0 1 1 2", b"surf 0 1 0 1 1 2", b"o part", b"g grp", b"s 1"])
            )
            out.append(rng.choice([b"usemtl red", b"mtllib /nonexistent/none.mtl", b"# comment"]))
        if mode == "short-faces" and rng.random() < 0.05:
            out.append(rng.choice([b"f 1", b"f 1 2", b"f", b"f 1/1 2/1"]))
    return b"\n".join(out)


def m_drop_lines(rng, data):
    lines = _lines(data)
    keep = [ln for ln in lines if rng.random() > 0.2]
    return b"\n".join(keep)


def m_garbage_token(rng, data):
    lines = _lines(data)
    i = rng.randrange(len(lines))
    toks = lines[i].split() or [b""]
    toks[rng.randrange(len(toks))] = rng.choice([b"\x01\x02", b"1.2.3", b"--1", b"1e", b"\xff\xfe", b"v", b"f", b"/"])
    lines[i] = b" ".join(toks)
    return b"\n".join(lines)


def m_only_faces(rng, data):
    lines = _lines(data)
    return b"\n".join(ln for ln in lines if not ln.startswith(b"v "))


def _obj_text(positions: np.ndarray, triangles: np.ndarray) -> bytes:
    """OBJ text of a generated mesh (0-based triangles), written with numpy (no loop per line)."""
    v = "\n".join("v " + " ".join(row) for row in np.char.mod("%.6f", positions).tolist())
    f = "\n".join("f " + " ".join(row) for row in (triangles + 1).astype(str).tolist())
    return (v + "\n" + f + "\n").encode()


def m_big_hole(rng, data, sizes=None):
    """A dome (a hemisphere of a few rings) whose rim is one hole of n boundary vertices, the rim jagged."""
    n = rng.choice((sizes or SIZES)["hole"])
    rings = 4
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    jag = 1.0 + 0.15 * rng.random() * np.sin(rng.randrange(3, 40) * t)
    elev = np.linspace(0.0, 0.5 * np.pi, rings + 1)[:-1]  # ring 0 is the rim; the pole closes the top
    ring_r = np.cos(elev)[:, None] * jag[None, :]
    pts = np.stack([ring_r * np.cos(t), ring_r * np.sin(t), np.repeat(np.sin(elev)[:, None], n, 1)], -1)
    pts = np.concatenate([pts.reshape(-1, 3), [[0.0, 0.0, 1.0]]])
    i = np.arange(n)
    j = (i + 1) % n
    quads = [(r * n + i, r * n + j, (r + 1) * n + j, (r + 1) * n + i) for r in range(rings - 1)]
    tris = [np.stack([a, b, c], 1) for a, b, c, d in quads] + [np.stack([a, c, d], 1) for a, b, c, d in quads]
    top = (rings - 1) * n
    tris.append(np.stack([top + i, top + j, np.full(n, rings * n)], 1))
    return _obj_text(pts, np.concatenate(tris))


def m_flat_grid(rng, data, sizes=None):
    """A flat square grid of k x k cells (2 k^2 triangles) in one plane, possibly tilted."""
    k = rng.choice((sizes or SIZES)["grid"])
    u = np.linspace(-1.0, 1.0, k + 1)
    x, y = np.meshgrid(u, u)
    pts = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], 1)
    if rng.random() < 0.5:  # tilted: the plane is no axis plane
        a = rng.random() * np.pi
        rot = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(a), -np.sin(a)], [0.0, np.sin(a), np.cos(a)]])
        pts = pts @ rot.T
    v = np.arange((k + 1) * (k + 1)).reshape(k + 1, k + 1)
    a, b, c, d = v[:-1, :-1].ravel(), v[:-1, 1:].ravel(), v[1:, 1:].ravel(), v[1:, :-1].ravel()
    return _obj_text(pts, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]))


MUTATIONS = [
    m_truncate,
    m_splice,
    m_delete_bytes,
    m_bad_index,
    m_bad_coordinate,
    m_zero_extent,
    m_flat,
    m_big_polygon,
    m_shuffle,
    m_utf16,
    m_face_syntax,
    m_whitespace,
    m_extras,
    m_drop_lines,
    m_garbage_token,
    m_only_faces,
    m_big_hole,
    m_flat_grid,
]
SIZED = (m_big_polygon, m_big_hole, m_flat_grid)  # generated meshes: they take the size table, not the base mesh


def techniques() -> tuple[str, ...]:
    """What the cases render, in turn: ``none`` and every technique of the registry."""
    from ..render import registry

    return ("none", *registry.REGISTRY)


def cases(seed: int, count: int, meshes: dict[str, bytes], large: bool = False):
    """``count`` cases, the same for the same seed: every mutation and hostile kind in turn, random inputs
    (``large``: the generated holes and grids at :data:`LARGE_SIZES`)."""
    rng = random.Random(seed)
    sizes = LARGE_SIZES if large else SIZES
    names = sorted(meshes)
    kinds = [m.__name__[2:] for m in MUTATIONS] + [f"special-{k}" for k in SPECIAL_KINDS]
    every = techniques()
    for i in range(count):
        kind = kinds[i % len(kinds)]
        technique = every[(i // len(kinds)) % len(every)]
        if kind.startswith("special-"):
            yield Case(f"{i:05d}_{kind}", special=kind[len("special-") :], technique=technique, kind=kind)
            continue
        base = rng.choice(names)
        mutate = MUTATIONS[kinds.index(kind)]
        data = _apply(mutate, rng, meshes[base], sizes)
        if mutate in SIZED:
            base = "generated"
        elif rng.random() < 0.15:  # a second mutation on top
            data = _apply(rng.choice([m for m in MUTATIONS if m not in SIZED]), rng, data, sizes)
        yield Case(f"{i:05d}_{kind}_{base}", data=data, technique=technique, kind=kind)


def _apply(mutate, rng, data: bytes, sizes=None) -> bytes:
    """One mutation; one that finds nothing to work on (no faces left, say) splices bytes instead."""
    try:
        return mutate(rng, data, sizes) if mutate in SIZED else mutate(rng, data)
    except (IndexError, ValueError):
        return m_splice(rng, data)


def make_file(case: Case, folder: str) -> tuple[str, bool]:
    """Put the case on disk; returns ``(path, usable)`` (False where the platform cannot make it)."""
    path = os.path.join(folder, case.name + case.suffix)
    kind = case.special
    if kind is None:
        with open(path, "wb") as fh:
            fh.write(case.data)
    elif kind == "directory":
        os.mkdir(path)
    elif kind == "fifo":
        if not hasattr(os, "mkfifo"):
            return path, False
        os.mkfifo(path)
    elif kind == "symlink-loop":
        os.symlink(path, path)
    elif kind == "dangling-symlink":
        os.symlink(path + ".missing", path)
    elif kind == "empty":
        open(path, "wb").close()
    elif kind == "unreadable":
        with open(path, "wb") as fh:
            fh.write(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
        os.chmod(path, 0)  # root still reads it: then it simply renders
    elif kind == "device":
        if not os.path.exists("/dev/zero"):
            return path, False
        os.symlink("/dev/zero", path)
    return path, True


# -- running --------------------------------------------------------------------------------------


class CaseTimeout(BaseException):
    """Raised into a case that ran past its time limit (a BaseException: no ``except Exception`` swallows it)."""


@contextlib.contextmanager
def _time_limit(seconds: float | None):
    """Raise :class:`CaseTimeout` in this thread after ``seconds`` (SIGALRM: the main thread of a POSIX
    process only; elsewhere, or without a limit, nothing is enforced and the caller's own limit holds,
    as ``scripts/fuzz.py``'s per-batch child timeout)."""
    if not seconds or not hasattr(signal, "setitimer") or threading.current_thread() is not threading.main_thread():
        yield
        return

    def expired(signum, frame):
        raise CaseTimeout()

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _call(argv: list[str], time_limit: float | None = None) -> tuple[int | str | None, str, str]:
    """``cli.main(argv)``: ``(exit code, stdout, stderr)``; the code is None after a traceback and
    ``"timeout"`` when the call ran past ``time_limit`` seconds."""
    from .. import cli

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            with _time_limit(time_limit):
                code = cli.main(argv)
        except CaseTimeout:
            code = "timeout"
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException:  # noqa: BLE001 - a traceback is exactly what the fuzzer looks for
            code = None
            err.write(traceback.format_exc())
    return code, out.getvalue(), err.getvalue()


_PYTHON_TEXT = re.compile(
    r"Traceback|Error:|Exception|numpy|ndarray|reshape|invalid literal|index \d+ is out of bounds"
)


def _stem(path: str) -> str:
    return os.path.splitext(os.path.basename(path))[0]


def check_one(
    path: str, case: Case, out_dir: str, size: str = "16x12", time_limit: float | None = CASE_SECONDS
) -> tuple[str, str | None]:
    """Render one file; ``(outcome, anomaly or None)`` with outcome ``rendered``, ``refused``, ``crashed``
    or ``timeout``."""
    extra = SMALL_MAPS if "shadow-map" in case.technique else []
    argv = ["-o", path, "--technique", case.technique, "--size", size, "--out", out_dir, "--quiet", *extra]
    t0 = time.perf_counter()
    code, _, err = _call(argv, time_limit)
    if code == "timeout":
        spent = time.perf_counter() - t0
        return "timeout", f"no answer within {time_limit:g} s ({case.technique}, stopped after {spent:.0f} s)"
    lines = [ln for ln in err.splitlines() if ln.strip()]
    label = case.technique
    outputs = sorted(os.listdir(out_dir)) if os.path.isdir(out_dir) else []
    temporaries = [n for n in outputs if n.startswith(".") or n.endswith(".tmp")]
    mine = [n for n in outputs if n.startswith(_stem(path) + "_")]
    if code is None:
        return "crashed", f"traceback: {lines[-1] if lines else '?'}"
    if temporaries:
        return "crashed", f"temporary files left: {temporaries}"
    if code == 0:
        want = {f"{_stem(path)}_{label}.png", f"{_stem(path)}_{label}.json"}
        if not want <= set(mine):
            return "rendered", f"exit 0 but outputs are {mine}"
        if lines:
            return "rendered", f"exit 0 with stderr: {lines[0]}"
        return "rendered", None
    if code == 2:
        if len(lines) != 1:
            return "refused", f"exit 2 with {len(lines)} stderr lines: {lines[:3]}"
        if not lines[0].startswith(f"render.py: error: {path}: "):
            return "refused", f"error line does not name the file: {lines[0]}"
        if _PYTHON_TEXT.search(lines[0]):
            return "refused", f"Python or numpy text in the message: {lines[0]}"
        if mine:
            return "refused", f"refused but wrote {mine}"
        return "refused", None
    return "crashed", f"exit code {code}: {lines[-1] if lines else ''}"


def run_cases(case_list, work_dir: str, log=None, time_limit: float | None = CASE_SECONDS) -> dict:
    """Check each case alone (each within ``time_limit`` seconds), then all the usable ones in one
    multi-file call (within the sum of their limits); return a summary."""
    inputs = os.path.join(work_dir, "in")
    os.makedirs(inputs, exist_ok=True)
    results, anomalies, paths = {}, [], []
    for case in case_list:
        path, usable = make_file(case, inputs)
        if not usable:
            results[case.name] = "skipped"
            continue
        out_dir = os.path.join(work_dir, "out", case.name)
        outcome, anomaly = check_one(path, case, out_dir, time_limit=time_limit)
        results[case.name] = outcome
        if anomaly:
            anomalies.append(f"{case.name}: {anomaly}")
        if log:
            log(f"{case.name}: {outcome}" + (f"  ANOMALY {anomaly}" if anomaly else ""))
        if case.technique == "none" and outcome in ("rendered", "refused"):
            paths.append((path, outcome))
    # the same files in one call: the good ones still render next to the bad ones
    together = os.path.join(work_dir, "together")
    if paths:
        argv = ["-o", *[p for p, _ in paths], "--size", "16x12", "--out", together, "--quiet"]
        code, _, err = _call(argv, time_limit * len(paths) if time_limit else None)
        if code == "timeout":
            anomalies.append(f"multi-file run: no answer within {time_limit * len(paths):g} s")
        else:
            written = set(os.listdir(together)) if os.path.isdir(together) else set()
            for p, outcome in paths:
                has = f"{_stem(p)}_none.png" in written
                if has != (outcome == "rendered"):
                    anomalies.append(f"multi-file run: {os.path.basename(p)} was {outcome} alone, png {has} together")
            errors = [ln for ln in err.splitlines() if ln.strip()]
            # a file named twice (two special cases linking to the same device) renders or is refused once
            refused = len({os.path.realpath(p) for p, o in paths if o == "refused"})
            if code is None or len(errors) != refused:
                anomalies.append(f"multi-file run: exit {code}, {len(errors)} error lines for {refused} refused files")
    counts = {k: list(results.values()).count(k) for k in ("rendered", "refused", "crashed", "timeout", "skipped")}
    return {"counts": counts, "anomalies": anomalies, "results": results}


def base_meshes(folder: str, names=("dodecahedron", "suzanne", "teapot", "spot")) -> dict[str, bytes]:
    out = {}
    for n in names:
        with open(os.path.join(folder, n + ".obj"), "rb") as fh:
            out[n] = fh.read()
    return out
