"""Command-line renders: ``python scripts/render.py ...`` or ``blender -b --python scripts/render.py -- ...``.

Like the original ``bin/shadow -o file.obj``: load OBJ files (or the built-in scene), place
lights and a camera in the scene's frame, render with a technique and write, per render,
``<stem>_<technique>.png``, a ``.json`` sidecar that reproduces it, and with ``--passes``
an ``.npz`` of data passes.  Bad input gets one line on stderr naming the file and the
problem and exit code 2; the other files of a multi-file call still render.
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
import time

import numpy as np

from .core.mesh import MeshError, floor_mesh, load_obj
from .core.scene import (
    LIGHT_TYPES,
    CameraSpec,
    Light,
    Scene,
    SceneObject,
    camera_from_placement,
    default_mesh_path,
    light_from_placement,
    scene_from_mesh,
)
from .output import files, naming
from .render import registry as technique_registry
from .render.renderer import to_srgb8

PROG = "render.py"
VERSION = "0.1.0"
EXIT_BAD_INPUT = 2
EXIT_NO_GPU = 3


class InputError(ValueError):
    """Bad input for one render; the message is the one line printed."""


EXIT_CODES = (
    (0, "every render written"),
    (1, "an internal error (a bug: a traceback)"),
    (EXIT_BAD_INPUT, "bad input: a file, flag, setting or output folder (one line each; the other files still render)"),
    (EXIT_NO_GPU, "no GPU context could be made"),
    (130, "interrupted by Ctrl-C (SIGINT)"),
    (143, "stopped by SIGTERM"),
)
"""Every exit status of ``render.py``, as ``--help`` and the README list them."""


class _OneLineParser(argparse.ArgumentParser):
    """argparse whose errors are one line (``render.py: error: ...``, exit 2) without the usage dump."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see --help)\n")


def attach_dash_values(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """``--size -5x10`` -> ``--size=-5x10``: a value that starts with ``-`` but is no option reaches its type.

    argparse reads such a value as an unknown option ("expected one argument"); joined to its flag,
    the option's own check answers in its words (``size must be positive``).
    """
    takes_value = {s for a in parser._actions if a.nargs is None for s in a.option_strings}
    known = {s for a in parser._actions for s in a.option_strings}
    out, i = [], 0
    while i < len(argv):
        arg = argv[i]
        nxt = argv[i + 1] if i + 1 < len(argv) else None
        if arg in takes_value and nxt is not None and nxt.startswith("-") and nxt != "--" and nxt not in known:
            out.append(f"{arg}={nxt}")
            i += 2
        else:
            out.append(arg)
            i += 1
    return out


# -- argument parsing ---------------------------------------------------------------------------


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 640x480, got {text!r}") from None
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError(f"size must be positive, got {text!r}")
    return w, h


def _floats(text: str, n: int, what: str) -> list[float]:
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise InputError(f"{what} must be {n} comma-separated numbers, got {text!r}") from None
    if len(values) != n or not all(np.isfinite(values)) or max(abs(v) for v in values) > MAX_PLACEMENT:
        raise InputError(
            f"{what} must be {n} finite comma-separated numbers (within +-{MAX_PLACEMENT:g}), got {text!r}"
        )
    return values


MAX_PLACEMENT = 1e6
"""Largest distance (bounding radii) or coordinate (world units) a --light/--camera spec may give."""


def _spec_numbers(kv: dict[str, str], keys, what: str) -> dict[str, float]:
    """The numeric keys of a spec as finite floats, or an InputError in plain words."""
    out = {}
    for k in keys:
        if k not in kv:
            continue
        try:
            value = float(kv[k])
        except ValueError:
            raise InputError(f"{what}: {k} must be a number, got {kv[k]!r}") from None
        if not np.isfinite(value):
            raise InputError(f"{what}: {k} must be a finite number, got {kv[k]!r}")
        if abs(value) > MAX_PLACEMENT:
            raise InputError(f"{what}: {k} must be within +-{MAX_PLACEMENT:g}, got {kv[k]!r}")
        out[k] = value
    return out


def _keyvalues(text: str, what: str) -> dict[str, str]:
    out = {}
    for item in filter(None, text.split(":")):
        if "=" not in item:
            raise InputError(f"{what}: expected key=value, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


LIGHT_KEYS = ("elev", "azim", "dist", "color", "energy", "angle", "blend", "radius", "size")


def parse_light(spec: str, center, radius) -> Light:
    """``TYPE[:key=value...]`` (see ``--help``) -> a :class:`Light` in the scene's frame."""
    type_, _, rest = spec.partition(":")
    type_ = type_.strip().lower()
    if type_ not in LIGHT_TYPES:
        raise InputError(f"--light {spec!r}: type must be one of {', '.join(LIGHT_TYPES)}")
    kv = _keyvalues(rest, f"--light {spec!r}")
    unknown = set(kv) - set(LIGHT_KEYS)
    if unknown:
        raise InputError(
            f"--light {spec!r}: unknown key(s) {', '.join(sorted(unknown))} (known: {', '.join(LIGHT_KEYS)})"
        )
    num = _spec_numbers(kv, [k for k in LIGHT_KEYS if k != "color"], f"--light {spec!r}")
    _check_light_size(type_, num, spec)
    kwargs = dict(
        elev=num.get("elev", 45.0),
        azim=num.get("azim", 30.0),
        dist=num.get("dist", 4.0),
        energy=num.get("energy"),
        angle=num.get("angle", 60.0),
        blend=num.get("blend", 0.15),
        light_radius=num.get("radius", 0.0),
        size=num.get("size", 0.0),
    )
    if "color" in kv:
        kwargs["color"] = _floats(kv["color"], 3, f"--light {spec!r} color")
    try:
        return light_from_placement(type_, np.asarray(center), radius, **kwargs)
    except (ValueError, OverflowError) as exc:
        raise InputError(f"--light {spec!r}: {exc}") from None


def _check_light_size(type_: str, num: dict, spec: str) -> None:
    """A light's size is never negative, and an area light has an area: refused, not clamped."""
    for key in ("radius", "size"):
        if num.get(key, 0.0) < 0:
            raise InputError(f"--light {spec!r}: {key} must be >= 0, got {num[key]:g}")
    if type_ == "area" and num.get("size", 0.0) <= 0:
        raise InputError(f"--light {spec!r}: an area light needs size > 0 (its side in bounding radii, e.g. size=0.4)")


CAMERA_KEYS = ("elev", "azim", "dist", "fov", "pos", "target")


def parse_camera(spec: str, center, radius) -> CameraSpec:
    kv = _keyvalues(spec, f"--camera {spec!r}")
    unknown = set(kv) - set(CAMERA_KEYS)
    if unknown:
        raise InputError(
            f"--camera {spec!r}: unknown key(s) {', '.join(sorted(unknown))} (known: {', '.join(CAMERA_KEYS)})"
        )
    kwargs = _spec_numbers(kv, ("elev", "azim", "dist", "fov"), f"--camera {spec!r}")
    if "pos" in kv:
        kwargs["pos"] = _floats(kv["pos"], 3, "--camera pos")
    if "target" in kv:
        if "pos" not in kv:
            raise InputError(f"--camera {spec!r}: target needs pos")
        kwargs["target"] = _floats(kv["target"], 3, "--camera target")
    try:
        return camera_from_placement(np.asarray(center), radius, **kwargs)
    except ValueError as exc:
        raise InputError(f"--camera {spec!r}: {exc}") from None


def build_parser() -> argparse.ArgumentParser:
    names = ["none", *sorted(technique_registry.REGISTRY), "all"]
    p = _OneLineParser(
        prog=PROG,
        description="Render a scene with shadow maps, shadow volumes or SSAO through Blender's gpu module.",
        epilog="Combinations: --technique ssao+shadow-map. "
        "Inside Blender: blender -b --python scripts/render.py -- ARGS. "
        "Exit codes: " + "; ".join(f"{code} {what}" for code, what in EXIT_CODES) + ".",
    )
    p.add_argument(
        "-o",
        "--obj",
        action="extend",
        nargs="+",
        metavar="PATH",
        default=[],
        help="mesh file(s) or glob(s) to render, each in its own scene: OBJ, and PLY, STL, OFF, glTF/GLB where "
        "trimesh is installed (default: the built-in dodecahedron)",
    )
    p.add_argument(
        "--technique",
        default="none",
        help=f"one of {', '.join(names)}, or a shadow+AO combination such as ssao+shadow-map (default none)",
    )
    p.add_argument("--lights", type=int, default=3, metavar="N", help="size of the default light rig (default 3)")
    p.add_argument(
        "--light",
        action="append",
        default=[],
        metavar="TYPE[:key=value...]",
        help="add a light, replacing the default rig: TYPE sun|spot|point|area; keys elev, azim (degrees around "
        "the mesh's bounding-box centre), dist (bounding radii), color=R,G,B, energy, angle (spot cone, "
        "degrees), blend (spot edge softness 0..1), radius (light size for soft shadows: bounding radii; for a "
        "sun the tangent of its angular radius), size (an area light's side, bounding radii: a square emitter "
        "facing the mesh)",
    )
    p.add_argument(
        "--camera",
        metavar="key=value[:key=value...]",
        help="elev, azim, dist, fov (degrees) in the scene frame, or pos=X,Y,Z:target=X,Y,Z in world units",
    )
    p.add_argument("--size", type=_size, default=(800, 600), metavar="WxH", help="image size (default 800x600)")
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (default ./out)")
    p.add_argument("--passes", action="store_true", help="also write <stem>_<technique>.npz with the data passes")
    p.add_argument("--scene", metavar="FILE.json", help="re-render the scene of a sidecar written earlier")
    p.add_argument("--keep-axes", action="store_true", help="use the OBJ's axes as they are (no Y-up to Z-up)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    for name in sorted(technique_registry.REGISTRY):
        technique_registry.REGISTRY[name].add_arguments(p)  # each adds its own argument group
    return p


# -- scenes -------------------------------------------------------------------------------------


def scene_for_obj(path: str, args) -> tuple[Scene, str]:
    mesh, axes = load_obj(path, keep_axes=args.keep_axes)
    mesh.source["keep_axes"] = bool(args.keep_axes)
    scene = scene_from_mesh(mesh, axes, n_lights=args.lights)
    if args.light:
        scene.lights = [parse_light(s, scene.center, scene.radius) for s in args.light]
    if args.camera:
        scene.camera = parse_camera(args.camera, scene.center, scene.radius)
    return scene, mesh.name


def _numbers_field(value, shape: tuple, name: str) -> None:
    """A sidecar field that must be finite numbers of ``shape``; InputError text without the path."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"field {name} must be numbers") from None
    if arr.shape != shape:
        want = "x".join(str(n) for n in shape) if len(shape) > 1 else f"{shape[0]} numbers"
        raise InputError(f"field {name} must be {want}, got shape {arr.shape or 'a single value'}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"field {name} has NaN or infinite numbers")


def _optional_number(d: dict, key: str, name: str, allow_null: bool = False) -> None:
    if key not in d or (allow_null and d[key] is None):
        return
    value = d[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
        raise InputError(f"field {name} must be a finite number >= 0")


def check_sidecar(data) -> None:
    """The fields :func:`scene_from_sidecar` reads, with a plain message for the first bad one."""

    def need(d, key, kind, name):
        if not isinstance(d, dict) or key not in d:
            raise InputError(f"missing field {name}")
        if not isinstance(d[key], kind):
            raise InputError(f"field {name} has the wrong type")
        return d[key]

    if not isinstance(data, dict):
        raise InputError("a sidecar is a JSON object, this file holds something else")
    for i, o in enumerate(need(data, "objects", list, "objects")):
        src = need(o, "source", dict, f"objects[{i}].source")
        kind = need(src, "type", str, f"objects[{i}].source.type")
        if kind == "floor":
            size = need(src, "size", (int, float), f"objects[{i}].source.size")
            if not (np.isfinite(size) and size > 0):
                raise InputError(f"field objects[{i}].source.size must be a positive number")
        elif kind == "obj":
            need(src, "path", str, f"objects[{i}].source.path")
        elif kind != "blender":
            raise InputError(f"field objects[{i}].source.type must be floor, obj or blender, got {kind!r}")
        _numbers_field(need(o, "matrix", list, f"objects[{i}].matrix"), (4, 4), f"objects[{i}].matrix")
        _numbers_field(need(o, "color", list, f"objects[{i}].color"), (3,), f"objects[{i}].color")
        _optional_number(o, "checker", f"objects[{i}].checker")
    cam = need(data, "camera", dict, "camera")
    for key in ("world_to_view", "view_to_clip"):
        _numbers_field(need(cam, key, list, f"camera.{key}"), (4, 4), f"camera.{key}")
    for i, light in enumerate(need(data, "lights", list, "lights")):
        type_ = need(light, "type", str, f"lights[{i}].type")
        if type_ not in LIGHT_TYPES:
            raise InputError(f"field lights[{i}].type must be one of {', '.join(LIGHT_TYPES)}, got {type_!r}")
        for key in ("position", "direction"):
            _numbers_field(need(light, key, list, f"lights[{i}].{key}"), (3,), f"lights[{i}].{key}")
        if "color" in light:
            _numbers_field(light["color"], (3,), f"lights[{i}].color")
        for key in ("energy", "spot_angle", "spot_blend", "radius"):
            _optional_number(light, key, f"lights[{i}].{key}", allow_null=key.startswith("spot"))
    for key in ("ambient", "background"):
        _numbers_field(need(data, key, list, key), (3,), key)
    frame = need(data, "frame", dict, "frame")
    _numbers_field(need(frame, "center", list, "frame.center"), (3,), "frame.center")
    radius = need(frame, "radius", (int, float), "frame.radius")
    if not (np.isfinite(radius) and radius > 0):
        raise InputError("field frame.radius must be a positive number")
    stem = data.get("stem", "scene")
    if not isinstance(stem, str) or not stem or os.sep in stem or (os.altsep and os.altsep in stem):
        raise InputError("field stem must be a file name (no folders)")
    if not isinstance(data.get("technique", "none"), str):
        raise InputError("field technique must be a technique name such as ssao+shadow-map")
    if not isinstance(data.get("settings", {}), dict):
        raise InputError("field settings must be an object of technique settings")
    for key in ("width", "height"):
        value = need(data, key, int, key)
        if not 1 <= value <= 1 << 20:
            raise InputError(f"field {key} must be a positive whole number, got {value}")


def scene_from_sidecar(path: str) -> tuple[Scene, dict]:
    """Rebuild the scene, view size and technique of a sidecar written by :func:`sidecar`."""
    import json

    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: line {exc.lineno}: not a readable JSON sidecar ({exc.msg.lower()})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a readable JSON sidecar (not UTF-8 text)") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, not a JSON sidecar") from None
    except OSError as exc:
        raise InputError(f"{path}: not a readable JSON sidecar ({exc.strerror or 'cannot read'})") from None
    except (ValueError, RecursionError):
        raise InputError(f"{path}: not a readable JSON sidecar") from None
    try:
        check_sidecar(data)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    try:
        objects = []
        for o in data["objects"]:
            src = o["source"]
            if src["type"] == "floor":
                mesh = floor_mesh(src["size"])
            elif src["type"] == "obj":
                mesh, _ = load_obj(src["path"], keep_axes=src.get("keep_axes", False))
                mesh.source.update(src)
            else:
                mesh = _blender_object_mesh(src, path)
            objects.append(SceneObject(mesh, o["matrix"], color=o["color"], checker=o.get("checker", 0.0)))
        cam = data["camera"]
        camera = CameraSpec(view_matrix=np.array(cam["world_to_view"]), proj_matrix=np.array(cam["view_to_clip"]))
        scene = Scene(
            objects=objects,
            lights=[Light.from_dict(d) for d in data["lights"]],
            camera=camera,
            ambient=np.array(data["ambient"]),
            background=np.array(data["background"]),
            center=np.array(data["frame"]["center"]),
            radius=float(data["frame"]["radius"]),
        )
        data["size"] = (int(data["width"]), int(data["height"]))
    except MeshError as exc:  # an OBJ the sidecar names: both files in the line
        raise InputError(f"{path}: {exc}") from None
    except KeyError as exc:
        raise InputError(f"{path}: sidecar is missing field {exc.args[0]!r}") from None
    except (TypeError, ValueError, IndexError):
        raise InputError(f"{path}: sidecar has a field of the wrong type or shape") from None
    return scene, data


def _blender_object_mesh(src: dict, sidecar_path: str):
    import bpy

    from .bridge.sync import from_blender_object

    obj = bpy.data.objects.get(src.get("object", ""))
    if obj is None:
        raise InputError(f"{sidecar_path}: Blender object {src.get('object')!r} is not in the open file")
    mesh = from_blender_object(obj, bpy.context.evaluated_depsgraph_get())
    if mesh is None:
        raise InputError(f"{sidecar_path}: Blender object {src.get('object')!r} has no geometry")
    return mesh


# -- outputs ------------------------------------------------------------------------------------


def sidecar(scene: Scene, view, frame, stem: str, image: str, npz: str | None, renderer_string: str) -> dict:
    import bpy

    def degrees_fov(proj):
        return float(np.degrees(2.0 * np.arctan(1.0 / proj[1, 1]))) if abs(proj[3, 3]) < 0.5 else None

    data = {
        "format": "shadow-toolkit-render/1",
        "tool_version": VERSION,
        "blender_version": bpy.app.version_string,
        "gpu_renderer": renderer_string,
        "stem": stem,
        "image": image,
        "passes": npz,
        "width": view.width,
        "height": view.height,
        "camera": {
            "world_to_view": view.view_matrix.tolist(),
            "view_to_clip": view.proj_matrix.tolist(),
            "position": view.position.tolist(),
            "fov_y_degrees": degrees_fov(view.proj_matrix),
        },
        "technique": frame.technique,
        "settings": frame.settings,
        "timings_ms": {k: round(v, 3) for k, v in frame.timings.items()},
        "info": frame.info,
        "warnings": frame.warnings,
    }
    data.update(scene.to_dict())
    return data


def render_scene(
    renderer, scene: Scene, stem: str, out_dir: str, techniques, settings, size, want_passes: bool, log=print
) -> list[str]:
    """Render ``scene`` once per technique combination; return the files written."""
    written = []
    view = scene.camera.view(*size)
    for names in techniques:
        label = technique_registry.technique_label(names)
        frame = renderer.render(scene, view, names, settings, passes=want_passes)
        base = os.path.join(out_dir, f"{stem}_{label}")
        image = base + ".png"
        npz = base + ".npz" if want_passes else None
        with files.OutputSet() as out:  # PNG, pictures, NPZ and sidecar appear together or not at all
            out.png(image, frame.srgb8())
            extra = {}
            for name, picture in frame.images.items():  # e.g. --sv-debug's view of the volumes
                extra[name] = f"{stem}_{label}_{name}.png"
                out.png(os.path.join(out_dir, extra[name]), to_srgb8(picture))
            if npz:
                out.npz(npz, frame.passes)
            data = sidecar(
                scene,
                view,
                frame,
                stem,
                os.path.basename(image),
                os.path.basename(npz) if npz else None,
                renderer.renderer_string,
            )
            data["extra_images"] = extra
            out.json(base + ".json", data)
        written += [image, base + ".json"] + ([npz] if npz else []) + [os.path.join(out_dir, e) for e in extra.values()]
        for w in frame.warnings:
            log(f"{PROG}: warning: {stem}: {w}")
        log(f"{image}  {frame.timings['total']:.1f} ms")
    return written


def mesh_warnings(scene: Scene) -> list[str]:
    """What the OBJ reader skipped in the scene's meshes, one line per mesh, naming the file."""
    out = []
    for obj in scene.objects:
        for w in getattr(obj.mesh, "warnings", ()):
            out.append(f"{obj.mesh.source.get('path', obj.mesh.name)}: {w}")
    return out


def _expand(patterns: list[str]) -> list[str]:
    out = []
    for pat in patterns:
        matches = sorted(glob.glob(pat)) if any(ch in pat for ch in "*?[") else []
        out.extend(matches or [pat])
    return naming.distinct_files(out)


def unused_settings(settings: dict, techniques, args) -> None:
    """Refuse a setting of a technique the run does not render (``--technique ssao --sm-filter hard``).

    A user who sets ``--sm-size`` expects shadow maps to change; rendering without them and saying
    nothing hides a typo in ``--technique``, so the setting is refused in one line (exit 2), the way a
    bad value of it is.  With ``--scene`` and no ``--technique`` the sidecar's own settings are used,
    so a setting given on the command line would be ignored: refused too.
    """
    rendered = {n for names in techniques for n in names}
    for name, given in settings.items():
        cls = technique_registry.REGISTRY[name]
        flags = [s.flag for s in cls.SETTINGS if s.flag and s.key in given]
        what = f"{', '.join(flags)} {'is a setting' if len(flags) == 1 else 'are settings'} of {name}"
        pronoun = "it" if len(flags) == 1 else "them"
        if args.scene and args.technique == "none":
            raise ValueError(
                f"{what}, but --scene re-renders its sidecar's own settings (add --technique to change them)"
            )
        if name not in rendered:
            raise ValueError(
                f"{what}, which --technique {args.technique} does not render (drop {pronoun}, or render {name} as well)"
            )


def _techniques(spec: str) -> list[tuple[str, ...]]:
    if spec == "all":
        return technique_registry.expand_all()
    return [technique_registry.parse_technique(spec)]


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else argv
    args = parser.parse_args(attach_dash_values(parser, argv))
    err = sys.stderr

    def fail(msg: str) -> None:
        print(f"{PROG}: error: {msg}", file=err)

    if not args.technique.strip():
        fail("--technique is empty: name one (none, a technique, a combination such as ssao+shadow-map, or all)")
        return EXIT_BAD_INPUT

    log = (lambda *a, **k: None) if args.quiet else print
    try:
        techniques = _techniques(args.technique)
        settings = {}
        for name, cls in technique_registry.REGISTRY.items():
            given = cls.settings_from_args(args)
            if given:
                settings[name] = given
        for names in techniques:  # validate settings before any work
            for n in names:
                technique_registry.REGISTRY[n].resolve(settings.get(n))
        unused_settings(settings, techniques, args)
    except ValueError as exc:
        fail(str(exc))
        return EXIT_BAD_INPUT
    if args.lights < 0:
        fail(f"--lights must be >= 0, got {args.lights}")
        return EXIT_BAD_INPUT
    try:
        files.check_output_folder(args.out)
    except files.OutputFolderError as exc:
        fail(str(exc))
        return EXIT_BAD_INPUT

    written: list[str] = []  # grows as renders land
    with files.interrupt_guard():
        try:
            return _render_jobs(args, techniques, settings, written, fail, log)
        except files.Interrupted as exc:
            print(f"{PROG}: {interrupted_line(exc.name, args.out)}", file=err)
            return exc.exit_code


def interrupted_line(signal_name: str, out_dir: str) -> str:
    """The one line of a run that SIGINT or SIGTERM stopped (after ``render.py: ``)."""
    how = "interrupted by Ctrl-C (SIGINT)" if signal_name == "SIGINT" else f"stopped by {signal_name}"
    return f"{how}: the renders finished before it are whole in {out_dir}, the one in progress left nothing"


def _render_jobs(args, techniques, settings, written: list[str], fail, log) -> int:
    """Render every job of the command line into ``args.out``; ``written`` grows as files land."""
    from .core.gpu_context import GPUContextError
    from .render.renderer import Renderer

    try:
        renderer = Renderer()
    except GPUContextError as exc:
        fail(str(exc))
        return EXIT_NO_GPU

    status = 0
    try:
        if args.scene:
            jobs = [("scene", args.scene)]
        else:
            jobs = [("obj", p) for p in _expand(args.obj)] or [("default", default_mesh_path())]
        stems, notes = naming.unique_stems([path for _, path in jobs]) if not args.scene else ([None], [])
        for (kind, path), unique_stem in zip(jobs, stems):
            start = time.perf_counter()
            try:
                if kind == "scene":
                    scene, data = scene_from_sidecar(path)
                    stem, size = data.get("stem", "scene"), data["size"]
                    techs = [technique_registry.parse_technique(data.get("technique", "none"))]
                    sets = data.get("settings", {})
                    if args.technique != "none":
                        techs, sets = techniques, settings
                else:
                    scene, stem = scene_for_obj(path, args)
                    stem = "default" if kind == "default" else unique_stem
                    size, techs, sets = args.size, techniques, settings
                for warning in mesh_warnings(scene):
                    log(f"{PROG}: warning: {warning}")
                written += render_scene(renderer, scene, stem, args.out, techs, sets, size, args.passes, log=log)
            except (MeshError, InputError) as exc:
                fail(str(exc))
                status = EXIT_BAD_INPUT
            except (ValueError, OSError) as exc:
                if files.signal_received():  # an error raised while a signal unwinds the render is the signal's
                    raise files.Interrupted(files.signal_received()) from exc
                if not isinstance(exc, OSError):
                    fail(f"{path}: {exc}")
                    status = EXIT_BAD_INPUT
                    continue
                where = exc.filename or args.out
                fail(f"{where}: cannot write output ({exc.strerror})" if exc.strerror else str(exc))
                status = EXIT_BAD_INPUT
            else:
                log(f"{path}: done in {time.perf_counter() - start:.2f} s")
    finally:
        with files.held_signals():
            renderer.free()
    log(written_summary(args.out, written, notes))
    return status


def written_summary(out_dir: str, written: list[str], notes: list[str] = ()) -> str:
    """The run's last line: the folder and the files written there (and any input renamed to stay apart)."""
    if not written:
        line = f"{PROG}: wrote nothing to {out_dir}"
    else:
        names = ", ".join(os.path.relpath(p, out_dir) for p in written)
        line = f"{PROG}: wrote {len(written)} file{'s' if len(written) != 1 else ''} to {out_dir}{os.sep}: {names}"
    return line + "".join(f"; {note}" for note in notes)


def blender_argv() -> list[str]:
    """Script arguments: after ``--`` inside Blender, else ``sys.argv[1:]``."""
    if "--" in sys.argv:
        return sys.argv[sys.argv.index("--") + 1 :]
    return sys.argv[1:]
