"""Pictures of penumbrae next to their reference: docs/images/soft_penumbra.png.

    .venv/bin/python scripts/soft_pictures.py [--out docs/images] [--size 320x240]

One light with a size (spot.obj under a spot light of radius 0.15 bounding radii): its
visibility from the ray-traced reference (64 rays per pixel to the light's disk, every
pixel), PCSS, soft shadow volumes with 16 samples and hard shadow volumes, side by side
with labels, plus each one's penumbra MAE against the reference.
"""

from __future__ import annotations

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402

from shadow_addon import cli  # noqa: E402

MESH = os.path.join(ROOT, "..", "shared", "assets", "spot.obj")
LIGHT = "spot:elev=55:azim=20:radius=0.15"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="soft_pictures.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=os.path.join(ROOT, "docs", "images"), help="output folder (default docs/images)")
    p.add_argument(
        "--size", type=cli._size, default=(320, 240), metavar="WxH", help="each picture's size (default 320x240)"
    )
    args = p.parse_args(argv)

    from shadow_addon.core.mesh import load_obj
    from shadow_addon.core.scene import light_mask, scene_from_mesh
    from shadow_addon.reference import compare
    from shadow_addon.reference.metrics import soft_shadow_metrics
    from shadow_addon.reference.oracle import Oracle
    from shadow_addon.render.renderer import Renderer

    mesh_path = MESH if os.path.exists(MESH) else os.path.join(ROOT, "assets", "spot.obj")
    mesh, axes = load_obj(mesh_path)
    scene = scene_from_mesh(mesh, axes, n_lights=0)
    scene.lights = [cli.parse_light(LIGHT, scene.center, scene.radius)]
    w, h = args.size
    with Renderer() as renderer:
        view = scene.camera.view(w, h)
        base = renderer.render(scene, view, passes=True)
        pos, nor = base.passes["position"], base.passes["normal"]
        mask = light_mask(scene.lights[0], pos, nor)
        ref = Oracle(scene).soft_visibility(pos, nor, scene.lights[0], rays=64, mask=mask)
        tiles = [compare.Tile("reference: 64 rays to the light", compare.gray(ref), 0, 0)]
        methods = [
            ("PCSS", "shadow-map", {"shadow-map": {"filter": "pcss"}}),
            ("volumes x16", "shadow-volume", {"shadow-volume": {"samples": 16}}),
            ("hard volumes", "shadow-volume", {}),
        ]
        for col, (label, tech, settings) in enumerate(methods, start=1):
            vis = renderer.render(scene, view, tech, settings, passes=True).passes["visibility"][0]
            m = soft_shadow_metrics(vis, ref, mask)
            shown = np.where(mask, vis, np.nan)
            tiles.append(Tile(f"{label}: penumbra MAE {m['penumbra_mae']:.3f}", compare.gray(shown), 0, col))
            print(f"{label}: {m}")
        sheet, _ = compare.contact_sheet(tiles, w, h, title="spot.obj, spot light of radius 0.15: light 1 visibility")
    path = os.path.join(args.out, "soft_penumbra.png")
    compare.write_sheet(path, sheet)
    print(path)
    return 0


def Tile(*args):  # noqa: N802 - the compare module's tile, imported late (it needs Blender)
    from shadow_addon.reference.compare import Tile as _Tile

    return _Tile(*args)


if __name__ == "__main__":
    sys.exit(main())
