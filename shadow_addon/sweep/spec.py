"""Sweep files: read one (YAML or JSON), check it, and expand it into items.

A sweep file names meshes (paths and globs), techniques (and combinations), light rigs,
cameras, sizes, and per-technique settings whose list values expand into a grid::

    out: sweeps/demo
    meshes: [../shared/assets/spot.obj, "../shared/assets/*.obj"]
    techniques: [shadow-map, shadow-volume, ssao+shadow-map]
    sizes: [320x240]
    lights: ["default", "sun:elev=30 point:elev=60:dist=3"]
    settings:
      shadow-map: {size: [1024, 2048], filter: [pcf, pcss]}
      shadow-volume: {casters: [both, auto]}
    fidelity: true

Relative paths (``out``, meshes) are relative to the folder of the sweep file.  A mesh matched
twice (a path and a glob) is one mesh.  Every combination of mesh x technique x (the grid of
that technique's settings) x rig x camera x size is one *item*; its key is a hash of everything
that decides its outputs (the mesh file's path and content, the technique, its settings after
defaults, the rig, the camera, the size and what is computed), so a sweep started again finds
what is done.
"""

from __future__ import annotations

import glob
import hashlib
import itertools
import json
import os
from dataclasses import dataclass, field

KEYS = {
    "out",
    "meshes",
    "techniques",
    "sizes",
    "lights",
    "cameras",
    "settings",
    "fidelity",
    "passes",
    "frames",
    "warmup",
    "ao_rays",
    "ao_pixels",
    "keep_axes",
}
"""Every key a sweep file may hold (anything else is an error: a typo must not be ignored)."""


class SpecError(ValueError):
    """A sweep file that cannot be run; the message is one line naming the file and the problem."""


@dataclass
class Spec:
    path: str  # the sweep file ("" for a dict given in code)
    base: str  # folder relative paths are taken from
    out: str  # absolute output folder
    meshes: list[str]  # absolute, deduplicated, in file order
    techniques: list[tuple[str, ...]]
    sizes: list[tuple[int, int]]
    lights: list[str]
    cameras: list[str]
    settings: dict  # technique -> {setting: [values]}
    fidelity: bool = False
    passes: bool = False
    frames: int = 3  # timed frames per item (median); the last one is the one written
    warmup: int = 1  # untimed frames first (shader compilation, caches)
    ao_rays: int = 32
    ao_pixels: int = 3000
    keep_axes: bool = False
    warnings: list[str] = field(default_factory=list)


def load(path: str, out: str | None = None) -> Spec:
    """Read and check a sweep file (``.yaml``/``.yml``/``.json``); ``out`` overrides its ``out``."""
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as exc:
        raise SpecError(f"{path}: cannot read sweep file ({exc.strerror or exc})") from None
    if path.lower().endswith(".json"):
        try:
            data = json.loads(text)
        except ValueError as exc:
            raise SpecError(f"{path}: not valid JSON ({exc})") from None
    else:
        import yaml  # YAML is a superset of JSON: any other name is read as YAML

        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise SpecError(f"{path}: not valid YAML ({' '.join(str(exc).split())})") from None
    base = os.path.dirname(os.path.abspath(path))
    return from_dict(data, base=base, path=path, out=out)


def _list(value, what: str, where: str) -> list:
    if value is None:
        return []
    if isinstance(value, (list, tuple)):
        return list(value)
    if isinstance(value, (str, int, float, bool)):
        return [value]
    raise SpecError(f"{where}: {what} must be a list or a single value, got {type(value).__name__}")


def _size(text, where: str) -> tuple[int, int]:
    from ..core.view import parse_size

    try:
        return parse_size(text)
    except ValueError as exc:
        raise SpecError(f"{where}: {exc}") from None


def expand_meshes(patterns: list[str], base: str) -> tuple[list[str], list[str]]:
    """Absolute mesh paths for ``patterns`` (relative to ``base``), duplicates dropped; and warnings.

    A glob matches in sorted order; a glob that matches nothing is a warning; a plain path is kept
    even if it does not exist (its items become error rows, like any other bad mesh).
    """
    out, seen, warnings = [], set(), []
    for pat in patterns:
        full = os.path.normpath(os.path.join(base, os.path.expanduser(str(pat))))
        if any(ch in full for ch in "*?["):
            matches = sorted(glob.glob(full))
            if not matches:
                warnings.append(f"mesh pattern {pat!r} matches no file")
        else:
            matches = [full]
        for m in matches:
            real = os.path.realpath(m)
            if real not in seen:
                seen.add(real)
                out.append(os.path.abspath(m))
    return out, warnings


def from_dict(data, base: str = ".", path: str = "", out: str | None = None) -> Spec:
    """Check a parsed sweep file; relative paths are taken from ``base``."""
    from ..render import registry

    where = path or "sweep"
    if not isinstance(data, dict):
        raise SpecError(f"{where}: a sweep file must be a mapping of keys (out, meshes, techniques, ...)")
    unknown = set(data) - KEYS
    if unknown:
        raise SpecError(f"{where}: unknown key(s) {', '.join(sorted(unknown))} (known: {', '.join(sorted(KEYS))})")
    base = os.path.abspath(base)
    out_dir = out if out is not None else data.get("out")
    if not out_dir:
        raise SpecError(f"{where}: 'out' (the output folder) is missing")
    out_dir = os.path.abspath(os.path.join(base, os.path.expanduser(str(out_dir))))
    meshes, warnings = expand_meshes(_list(data.get("meshes"), "meshes", where), base)
    if not meshes:
        raise SpecError(f"{where}: no meshes (give paths or globs under 'meshes')")
    techniques = []
    for t in _list(data.get("techniques", ["none"]), "techniques", where):
        try:
            names = registry.expand_all() if t == "all" else [registry.parse_technique(str(t))]
        except ValueError as exc:
            raise SpecError(f"{where}: {exc}") from None
        techniques += [n for n in names if n not in techniques]
    sizes = [_size(s, where) for s in _list(data.get("sizes", ["320x240"]), "sizes", where)]
    lights = [str(s).strip() or "default" for s in _list(data.get("lights", ["default"]), "lights", where)]
    cameras = [str(s).strip() or "default" for s in _list(data.get("cameras", ["default"]), "cameras", where)]
    settings_in = data.get("settings") or {}
    if not isinstance(settings_in, dict):
        raise SpecError(f"{where}: settings must map technique -> {{setting: value or [values]}}")
    settings = {}
    used = {n for names in techniques for n in names}
    for tech, grid in settings_in.items():
        if tech not in registry.REGISTRY:
            known = ", ".join(sorted(registry.REGISTRY))
            raise SpecError(f"{where}: settings for unknown technique {tech!r} (known: {known})")
        if not isinstance(grid, dict):
            raise SpecError(f"{where}: settings of {tech} must map setting -> value or [values]")
        unknown = set(grid) - set(registry.REGISTRY[tech].defaults)
        if unknown:
            known = ", ".join(sorted(registry.REGISTRY[tech].defaults))
            raise SpecError(f"{where}: {tech}: unknown setting(s) {', '.join(sorted(unknown))} (known: {known})")
        settings[tech] = {k: _list(v, f"{tech}.{k}", where) for k, v in grid.items()}
        if tech not in used:
            warnings.append(f"settings for {tech} are unused: no technique of the sweep runs it")

    def number(key, default, lo):
        value = data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            raise SpecError(f"{where}: {key} must be an integer >= {lo}, got {value!r}")
        return value

    return Spec(
        path=path,
        base=base,
        out=out_dir,
        meshes=meshes,
        techniques=techniques,
        sizes=sizes,
        lights=lights,
        cameras=cameras,
        settings=settings,
        fidelity=bool(data.get("fidelity", False)),
        passes=bool(data.get("passes", False)),
        frames=number("frames", 3, 1),
        warmup=number("warmup", 1, 0),
        ao_rays=number("ao_rays", 32, 1),
        ao_pixels=number("ao_pixels", 3000, 1),
        keep_axes=bool(data.get("keep_axes", False)),
        warnings=warnings,
    )


def settings_grid(spec: Spec, names: tuple[str, ...]) -> list[dict]:
    """Every settings point for one technique combination: ``[{technique: {setting: value}}, ...]``."""
    axes = [(n, k, vals) for n in names for k, vals in spec.settings.get(n, {}).items()]
    points = []
    for combo in itertools.product(*(vals for _, _, vals in axes)):
        point: dict = {}
        for (n, k, _), v in zip(axes, combo):
            point.setdefault(n, {})[k] = v
        points.append(point)
    return points or [{}]


def file_signature(path: str) -> str:
    """Content hash of a mesh file (``missing`` / ``unreadable`` when it cannot be read)."""
    h = hashlib.blake2b(digest_size=16)
    try:
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    except FileNotFoundError:
        return "missing"
    except OSError:
        return "unreadable"
    return h.hexdigest()


def settings_label(settings: dict) -> str:
    """``shadow-map.size=1024 shadow-map.filter=pcf`` (``defaults`` when empty): one point of the grid."""
    parts = [f"{n}.{k}={v}" for n, s in settings.items() for k, v in s.items()]
    return " ".join(parts) if parts else "defaults"


def plan(spec: Spec) -> list[dict]:
    """The items of a sweep, in a stable order (mesh-major: a worker tends to keep one mesh)."""
    from ..render import registry

    signatures = {m: file_signature(m) for m in spec.meshes}
    items = []
    for mesh in spec.meshes:
        stem = os.path.splitext(os.path.basename(mesh))[0]
        for names in spec.techniques:
            label = registry.technique_label(names)
            for point in settings_grid(spec, names):
                error = None
                try:
                    resolved = {n: registry.REGISTRY[n].resolve(point.get(n)) for n in names}
                except ValueError as exc:  # a bad value in the grid: that item is an error row
                    resolved, error = point, str(exc)
                for rig in spec.lights:
                    for camera in spec.cameras:
                        for w, h in spec.sizes:
                            identity = {
                                "mesh": os.path.realpath(mesh),
                                "mesh_content": signatures[mesh],
                                "keep_axes": spec.keep_axes,
                                "technique": label,
                                "settings": resolved,
                                "rig": rig,
                                "camera": camera,
                                "size": [w, h],
                                "fidelity": spec.fidelity,
                                "passes": spec.passes,
                                "frames": spec.frames,
                                "warmup": spec.warmup,
                                "ao": [spec.ao_rays, spec.ao_pixels] if spec.fidelity else None,
                            }
                            digest = hashlib.sha256(
                                json.dumps(identity, sort_keys=True, default=str).encode()
                            ).hexdigest()
                            key = f"{stem}_{label}_{digest[:12]}"
                            items.append(
                                {
                                    "item": key,
                                    "dir": os.path.join(spec.out, "items", key),
                                    "mesh": mesh,
                                    "mesh_name": stem,
                                    "technique": label,
                                    "names": list(names),
                                    "settings": point,
                                    "settings_label": settings_label(point),
                                    "rig": rig,
                                    "camera": camera,
                                    "width": w,
                                    "height": h,
                                    "fidelity": spec.fidelity,
                                    "passes": spec.passes,
                                    "frames": spec.frames,
                                    "warmup": spec.warmup,
                                    "ao_rays": spec.ao_rays,
                                    "ao_pixels": spec.ao_pixels,
                                    "keep_axes": spec.keep_axes,
                                    "plan_error": error,
                                }
                            )
    return items
