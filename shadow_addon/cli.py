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

from .core.errors import InputError
from .core.mesh import MeshError, load_obj
from .core.placement import parse_camera, parse_light
from .core.scene import CAMERA_PLACEMENT, LIGHT_PLACEMENT, Scene, default_mesh_path, scene_from_mesh
from .core.view import parse_size
from .output import files, naming, sidecar
from .render import registry as technique_registry
from .render.renderer import to_srgb8

PROG = "render.py"
VERSION = sidecar.TOOL_VERSION
EXIT_BAD_INPUT = 2
EXIT_NO_GPU = 3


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
        return parse_size(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_mesh_argument(parser, help: str) -> None:
    """``-o/--obj PATH...``: files or globs, repeatable (what render.py and compare.py take; `_expand` reads it)."""
    parser.add_argument("-o", "--obj", action="extend", nargs="+", metavar="PATH", default=[], help=help)


def build_parser() -> argparse.ArgumentParser:
    names = ["none", *sorted(technique_registry.REGISTRY), "all"]
    p = _OneLineParser(
        prog=PROG,
        description="Render a scene with shadow maps, shadow volumes or SSAO through Blender's gpu module.",
        epilog="Combinations: --technique ssao+shadow-map. "
        "Inside Blender: blender -b --python scripts/render.py -- ARGS. "
        "Exit codes: " + "; ".join(f"{code} {what}" for code, what in EXIT_CODES) + ".",
    )
    add_mesh_argument(
        p,
        "mesh file(s) or glob(s) to render, each in its own scene: OBJ, and PLY, STL, OFF, glTF/GLB where "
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
    p.add_argument(
        "--allow-changed-mesh",
        action="store_true",
        help="with --scene: render an OBJ that changed since the sidecar was written, with a warning "
        "(default: refused)",
    )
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
            data = sidecar.build(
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
                    scene, data = sidecar.read(path, _blender_object_mesh, args.allow_changed_mesh)
                    for warning in data["read_warnings"]:
                        log(f"{PROG}: warning: {warning}")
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
