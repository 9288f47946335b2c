"""Render one scene with every technique, Blender's engines and the reference; write a contact sheet.

    .venv/bin/python scripts/compare.py [-o mesh.obj [more.obj 'dir/*.obj']] [--light ...] [--size 320x240]
                                        [--out DIR] [--no-peers] [--quiet]

Writes, per mesh, ``<stem>_sheet.png`` (labelled tiles: images, visibility and AO passes, error heat
maps against the ray-cast reference) and ``<stem>_sheet.json`` (every figure, and each
tile's box in the sheet).  A bad mesh is one error line and exit code 2; the other meshes still
render.  With tqdm installed and stdout a terminal, a progress bar names the step running (the
reference, each technique, each engine: EEVEE's first frame takes a while); ``--quiet`` turns it
and the output lines off.  The work is in :mod:`shadow_addon.reference.compare`.
"""

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from shadow_addon import cli  # noqa: E402

SOFT_SETTINGS = {"shadow-map": {"filter": "pcss"}, "shadow-volume": {"samples": 16}}
"""What ``--soft`` renders the techniques with."""


def main(argv=None) -> int:
    from shadow_addon.reference.compare import default_ao_radius

    p = argparse.ArgumentParser(prog="compare.py", description=__doc__.split("\n\n")[0])
    cli.add_mesh_argument(p, "OBJ file(s) or glob(s), one sheet each (default: the built-in dodecahedron)")
    p.add_argument("--light", action="append", default=[], help="as in render.py; the first light is compared")
    p.add_argument("--lights", type=int, default=1, help="size of the default rig (default 1)")
    p.add_argument("--camera", help="as in render.py")
    p.add_argument("--size", type=cli._size, default=(320, 240), metavar="WxH", help="tile size (default 320x240)")
    p.add_argument("--out", default="out", help="output folder (default ./out)")
    p.add_argument("--no-peers", action="store_true", help="skip Workbench, EEVEE and Cycles")
    p.add_argument("--samples", type=int, default=16, help="samples for EEVEE and Cycles (default 16)")
    p.add_argument(
        "--ao-radius",
        type=float,
        help=f"AO radius in world units (default: SSAO's radius setting, {default_ao_radius():g})",
    )
    p.add_argument(
        "--soft",
        action="store_true",
        help="soft shadows: shadow maps with PCSS and shadow volumes with 16 light samples (give the first "
        "--light a radius or size); the sheet gains a signed soft-shadow error column",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar and no output lines, only errors")
    args = p.parse_args(argv)

    from shadow_addon.core.scene import default_mesh_path
    from shadow_addon.output.progress import Progress
    from shadow_addon.render.renderer import Renderer

    paths = cli._expand(args.obj) or [None]  # globs as render.py expands them; a mesh named twice renders once
    status = 0
    with Renderer() as renderer:
        for path in paths:
            try:
                written = sheet_for(renderer, path or default_mesh_path(), path is None, args, Progress)
            except (ValueError, OSError) as exc:  # MeshError and InputError are ValueErrors: one line each
                print(f"compare.py: error: {exc}", file=sys.stderr)
                status = 2
                continue
            if not args.quiet:
                print(written)
    return status


def sheet_for(renderer, path: str, is_default: bool, args, Progress) -> str:
    """One mesh's sheet and JSON; returns the PNG's path."""
    from shadow_addon.core.scene import default_rig
    from shadow_addon.output import files
    from shadow_addon.reference import compare

    ns = argparse.Namespace(keep_axes=False, lights=args.lights, light=args.light, camera=args.camera)
    scene, stem = cli.scene_for_obj(path, ns)
    if not args.light:
        scene.lights = default_rig(args.lights, scene.center, scene.radius, type="point")
    stem = "default" if is_default else stem
    peers = () if args.no_peers else ("workbench", "eevee", "cycles")
    with Progress(compare.steps(peers), desc=stem, quiet=args.quiet) as bar:
        tiles, figures = compare.build_tiles(
            renderer,
            scene,
            *args.size,
            peers=peers,
            ao_radius=args.ao_radius,
            samples=args.samples,
            settings=SOFT_SETTINGS if args.soft else None,
            log=bar.step,
        )
        sheet, boxes = compare.contact_sheet(tiles, *args.size, title=f"{stem}: techniques vs Blender vs ray cast")
    figures["tiles"] = boxes
    figures["scene"] = scene.to_dict()
    base = os.path.join(args.out, f"{stem}_sheet")
    compare.write_sheet(base + ".png", sheet)
    files.write_json(base + ".json", figures)
    return base + ".png"


if __name__ == "__main__":
    sys.exit(main(sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else None))
