"""A Blender scene as users build it, through the toolkit's engine path and through EEVEE: docs/images/user_scene.png.

    .venv/bin/python scripts/scene_pictures.py [--out docs/images] [--size 480x320] [--eevee-samples 16]

The scene is :func:`shadow_addon.reference.scenes.user_scene` (materials of four kinds, modifiers,
a linked duplicate, a collection instance, geometry-nodes instances, a hidden object) on a
floor, under an area light and a sun, with a grey world.  The toolkit reads it exactly as F12
does (``bridge.sync.scene_from_blender(render=True)``) and renders it with SSAO and soft shadow
maps (PCSS); EEVEE renders the same Blender scene.  Both images use the Standard view transform.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from shadow_addon import cli  # noqa: E402


def build(scene) -> None:
    import bpy
    from mathutils import Vector

    from shadow_addon.bridge import scene_build
    from shadow_addon.reference import scenes

    scenes.user_scene(scene)
    floor = scenes.mesh_object(
        scene, "Floor", bpy.ops.mesh.primitive_plane_add, (0, 0, -0.05), scenes.material("Floor", (0.6, 0.6, 0.6))
    )
    floor.scale = (14, 6, 1)
    area = scenes.link(scene, bpy.data.objects.new("Key", bpy.data.lights.new("Key", "AREA")))
    area.data.energy, area.data.size, area.data.shape = 900.0, 1.5, "SQUARE"
    area.location = (-3.0, -6.0, 7.0)
    area.rotation_euler = (Vector((0, 0, 1)) - area.location).to_track_quat("-Z", "Y").to_euler()
    sun = bpy.data.objects["Sun"]
    sun.data.energy, sun.data.angle = 1.5, 0.05
    scene.world = scene_build.world("Grey", (0.05, 0.05, 0.06))
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="scene_pictures.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=os.path.join(ROOT, "docs", "images"), help="output folder (default docs/images)")
    p.add_argument(
        "--size", type=cli._size, default=(480, 320), metavar="WxH", help="each picture's size (default 480x320)"
    )
    p.add_argument("--eevee-samples", type=int, default=16, metavar="N", help="EEVEE render samples (default 16)")
    args = p.parse_args(argv)

    import bpy

    from shadow_addon.bridge.sync import scene_from_blender
    from shadow_addon.core import compat
    from shadow_addon.core.gpu_context import ensure_gpu
    from shadow_addon.output import files
    from shadow_addon.reference import compare
    from shadow_addon.render.renderer import Renderer, to_srgb8

    ensure_gpu()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bl = bpy.context.scene
    build(bl)
    w, h = args.size
    bl.render.resolution_x, bl.render.resolution_y, bl.render.resolution_percentage = w, h, 100
    settings = {"shadow-map": {"filter": "pcss"}}
    with Renderer() as renderer:
        scene = scene_from_blender(bl, bpy.context.evaluated_depsgraph_get(), w, h, render=True)
        frame = renderer.render(scene, scene.camera.view(w, h), "ssao+shadow-map", settings)
        ours = to_srgb8(frame.color)[..., :3]
        for warning in frame.warnings:
            print(f"scene_pictures.py: {warning}")
    bl.render.engine = compat.engine_id("BLENDER_EEVEE")
    bl.eevee.taa_render_samples = args.eevee_samples
    bl.render.image_settings.file_format = "OPEN_EXR"
    with tempfile.TemporaryDirectory() as tmp:
        bl.render.filepath = os.path.join(tmp, "eevee.exr")
        bpy.ops.render.render(write_still=True)
        eevee = to_srgb8(files.read_image(bl.render.filepath))[..., :3]
    tiles = [
        compare.Tile("Shadow Toolkit (F12's reading): ssao+shadow-map, PCSS", ours, 0, 0),
        compare.Tile(f"EEVEE, {args.eevee_samples} samples", eevee, 0, 1),
    ]
    sheet, _ = compare.contact_sheet(tiles, w, h, title="A user's scene: materials, modifiers, instances, area light")
    path = os.path.join(args.out, "user_scene.png")
    compare.write_sheet(path, sheet)
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
