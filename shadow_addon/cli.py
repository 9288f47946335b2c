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
    CAMERA_PLACEMENT,
    LIGHT_PLACEMENT,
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
from .core.view import parse_size
from .output import files
from .render import registry as technique_registry
from .render.renderer import to_srgb8

PROG = "render.py"
VERSION = "0.1.0"
EXIT_BAD_INPUT = 2
EXIT_NO_GPU = 3


class InputError(ValueError):
    """Bad input for one render; the message is the one line printed."""


# -- argument parsing ---------------------------------------------------------------------------


def _size(text: str) -> tuple[int, int]:
    try:
        return parse_size(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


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


LIGHT_KEYS = tuple(k.key for k in LIGHT_PLACEMENT)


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
    kwargs = {k.arg or k.key: num[k.key] for k in LIGHT_PLACEMENT if k.key in num}  # the rest: LIGHT_DEFAULTS
    if "color" in kv:
        kwargs["color"] = _floats(kv["color"], 3, f"--light {spec!r} color")
    try:
        return light_from_placement(type_, np.asarray(center), radius, **kwargs)
    except (ValueError, OverflowError) as exc:
        raise InputError(f"--light {spec!r}: {exc}") from None


CAMERA_KEYS = tuple(k.key for k in CAMERA_PLACEMENT)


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
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Render a scene with shadow maps, shadow volumes or SSAO through Blender's gpu module.",
        epilog="Combinations: --technique ssao+shadow-map. "
        "Inside Blender: blender -b --python scripts/render.py -- ARGS",
    )
    p.add_argument(
        "-o",
        "--obj",
        action="extend",
        nargs="+",
        metavar="PATH",
        default=[],
        help="OBJ file(s) or glob(s) to render, each in its own scene (default: the built-in dodecahedron)",
    )
    p.add_argument(
        "--technique",
        default="none",
        help=f"one of {', '.join(names)}, or a shadow+AO combination such as ssao+shadow-map",
    )
    p.add_argument("--lights", type=int, default=3, metavar="N", help="size of the default light rig (default 3)")
    p.add_argument(
        "--light",
        action="append",
        default=[],
        metavar="TYPE[:key=value...]",
        help="add a light, replacing the default rig: TYPE sun|spot|point|area; keys: "
        + "; ".join(k.describe() for k in LIGHT_PLACEMENT),
    )
    p.add_argument(
        "--camera",
        metavar="key=value[:key=value...]",
        help="the camera, in the scene frame or with pos=X,Y,Z:target=X,Y,Z in world units; keys: "
        + "; ".join(k.describe() for k in CAMERA_PLACEMENT),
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
        files.write_png(image, frame.srgb8())
        extra = {}
        for name, picture in frame.images.items():  # e.g. --sv-debug's view of the volumes
            extra[name] = f"{stem}_{label}_{name}.png"
            files.write_png(os.path.join(out_dir, extra[name]), to_srgb8(picture))
        if npz:
            files.write_npz(npz, frame.passes)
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
        files.write_json(base + ".json", data)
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
    return out


def _techniques(spec: str) -> list[tuple[str, ...]]:
    if spec == "all":
        return technique_registry.expand_all()
    return [technique_registry.parse_technique(spec)]


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    err = sys.stderr

    def fail(msg: str) -> None:
        print(f"{PROG}: error: {msg}", file=err)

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
    except ValueError as exc:
        fail(str(exc))
        return EXIT_BAD_INPUT
    if args.lights < 0:
        fail(f"--lights must be >= 0, got {args.lights}")
        return EXIT_BAD_INPUT

    from .core.gpu_context import GPUContextError
    from .render.renderer import Renderer

    try:
        renderer = Renderer()
    except GPUContextError as exc:
        fail(str(exc))
        return EXIT_NO_GPU

    status = 0
    written: list[str] = []
    try:
        if args.scene:
            jobs = [("scene", args.scene)]
        else:
            jobs = [("obj", p) for p in _expand(args.obj)] or [("default", default_mesh_path())]
        for kind, path in jobs:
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
                    if kind == "default":
                        stem = "default"
                    size, techs, sets = args.size, techniques, settings
                for warning in mesh_warnings(scene):
                    log(f"{PROG}: warning: {warning}")
                written += render_scene(renderer, scene, stem, args.out, techs, sets, size, args.passes, log=log)
            except (MeshError, InputError) as exc:
                fail(str(exc))
                status = EXIT_BAD_INPUT
            except ValueError as exc:
                fail(f"{path}: {exc}")
                status = EXIT_BAD_INPUT
            except OSError as exc:
                where = exc.filename or args.out
                fail(f"{where}: cannot write output ({exc.strerror})" if exc.strerror else str(exc))
                status = EXIT_BAD_INPUT
            else:
                log(f"{path}: done in {time.perf_counter() - start:.2f} s")
    finally:
        renderer.free()
    log(written_summary(args.out, written))
    return status


def written_summary(out_dir: str, written: list[str]) -> str:
    """The run's last line: the folder and the files written there."""
    if not written:
        return f"{PROG}: wrote nothing to {out_dir}"
    names = ", ".join(os.path.relpath(p, out_dir) for p in written)
    return f"{PROG}: wrote {len(written)} file{'s' if len(written) != 1 else ''} to {out_dir}{os.sep}: {names}"


def blender_argv() -> list[str]:
    """Script arguments: after ``--`` inside Blender, else ``sys.argv[1:]``."""
    if "--" in sys.argv:
        return sys.argv[sys.argv.index("--") + 1 :]
    return sys.argv[1:]
