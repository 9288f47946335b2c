"""Fuzz cases of the other mesh formats (PLY, STL, OFF, GLB through trimesh), run like the OBJ cases of
:mod:`.fuzz` (``fuzz.run_cases``): each base mesh written in every format, left intact or mutated."""

from __future__ import annotations

import os
import random

import numpy as np

from . import fuzz

FORMAT_SUFFIXES = (".ply", ".ply", ".stl", ".stl", ".off", ".glb")  # binary and ASCII PLY and STL


def _format_bytes(mesh, suffix: str, variant: int) -> bytes:
    """A base mesh written as ``suffix`` by trimesh: variant 0 binary (with normals and colours where the
    format has them), 1 ASCII."""
    import trimesh

    tm = trimesh.Trimesh(mesh.positions, mesh.triangles, process=False)
    if suffix == ".ply":
        tm.vertex_normals = mesh.vertex_normals
        tm.visual.vertex_colors = (np.abs(mesh.vertex_normals) * 255).astype(np.uint8)
        return trimesh.exchange.ply.export_ply(tm, encoding="binary" if variant == 0 else "ascii", vertex_normal=True)
    if suffix == ".stl":
        return (
            trimesh.exchange.stl.export_stl(tm) if variant == 0 else trimesh.exchange.stl.export_stl_ascii(tm).encode()
        )
    data = tm.export(file_type=suffix[1:])
    return data if isinstance(data, bytes) else data.encode()


def _format_mutations(rng, data: bytes, suffix: str) -> tuple[str, bytes]:
    """One mutation of a PLY/STL/OFF/GLB file's bytes: ``(kind, bytes)``."""
    choices = ["intact", "truncate", "splice", "delete_bytes", "header"]
    if suffix == ".stl":
        choices.append("zero_triangles")
    if suffix == ".glb":
        choices.append("no_mesh")
    if data[:3] == b"OFF" or b"format ascii" in data[:200]:
        choices.append("bad_number")
    kind = rng.choice(choices)
    if kind == "intact":
        return kind, data
    if kind == "header":  # damage the first bytes, where each format says what it is
        cut = rng.randrange(1, min(len(data), 120))
        return kind, bytes(rng.randrange(256) for _ in range(cut)) + data[cut:]
    if kind == "zero_triangles":
        return kind, data[:80] + b"\0\0\0\0" if not data.startswith(b"solid") else b"solid empty\nendsolid empty\n"
    if kind == "no_mesh":
        import json
        import struct

        doc = json.dumps({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": []}]}).encode()
        doc += b" " * (-len(doc) % 4)
        return kind, b"glTF" + struct.pack("<II", 2, 20 + len(doc)) + struct.pack("<I", len(doc)) + b"JSON" + doc
    if kind == "bad_number":
        head, sep, body = data.partition(b"end_header\n") if b"end_header" in data else data.partition(b"\n")
        words = body.split(b" ")
        i = rng.randrange(len(words))
        words[i] = rng.choice([b"nan", b"inf", b"1e300", b"x", b"-7", b"99999999"])
        return kind, head + sep + b" ".join(words)
    mutate = {"truncate": fuzz.m_truncate, "splice": fuzz.m_splice, "delete_bytes": fuzz.m_delete_bytes}[kind]
    return kind, mutate(rng, data)


def format_cases(seed: int, count: int, meshes: dict[str, bytes]):
    """``count`` cases of the other mesh formats (needs trimesh to make them): every base mesh written as
    PLY (binary, ASCII), STL (binary, ASCII), OFF and GLB, then left intact or mutated (truncated, spliced,
    bytes deleted, header damaged, an STL of zero triangles, a GLB with no mesh, a bad number)."""
    import tempfile

    from ..core.mesh import load_obj

    rng = random.Random(seed)
    bases = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, data in sorted(meshes.items()):
            path = os.path.join(tmp, name + ".obj")
            with open(path, "wb") as fh:
                fh.write(data)
            bases[name] = load_obj(path)[0]
    names = sorted(bases)
    every = fuzz.techniques()
    for i in range(count):
        suffix = FORMAT_SUFFIXES[i % len(FORMAT_SUFFIXES)]
        variant = (i // len(FORMAT_SUFFIXES)) % 2 if suffix in (".ply", ".stl") else 0
        base = rng.choice(names)
        kind, data = _format_mutations(rng, _format_bytes(bases[base], suffix, variant), suffix)
        technique = every[(i // len(FORMAT_SUFFIXES)) % len(every)]
        name = f"{i:05d}_{suffix[1:]}{variant}_{kind}_{base}"
        yield fuzz.Case(name, data=data, technique=technique, kind=f"{suffix[1:]}-{kind}", suffix=suffix)
