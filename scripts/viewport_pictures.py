"""The pictures of docs/addon.md's viewport section, drawn offscreen the way the 3D view draws them.

    python scripts/viewport_pictures.py [--out docs/images] [--size 480x270] [--technique ssao+shadow-volume]

With no window, Blender's own Solid shading comes from a Workbench render of the demo scene
(studio light, material colours, no shadows, Standard view transform): that is what the
viewport's colour buffer holds in Solid mode.  The add-on's draw function
(:func:`shadow_addon.blender.overlay.draw_view`) then draws into a framebuffer that stands for the
viewport's buffers, and the picture is composed as Blender's display shader does:

- ``viewport_solid.png``: Blender alone;
- ``viewport_shadows.png``: Shadows over Blender: an empty overlay buffer, the handler's alpha,
  then ``solid * (1 - alpha) + overlay`` (display-linear, the Standard view transform);
- ``viewport_replace.png``: Replace: the handler's sRGB picture;
- ``viewport_rendered.png``: Rendered shading: the engine's scene-linear frame, Standard view.

Blender's overlays (outlines, grid, gizmos, text) are not drawn without a window; in Shadows
mode they keep their colours (see docs/addon.md).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)


def _srgb_to_linear(c):
    import numpy as np

    return np.where(c <= 0.04045, c / 12.92, np.power((c + 0.055) / 1.055, 2.4))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="viewport_pictures.py", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "images"), help="output folder (default docs/images)")
    ap.add_argument("--size", default="480x270", metavar="WxH", help="each picture's size (default 480x270)")
    ap.add_argument(
        "--technique", default="ssao+shadow-volume", help="the overlay's technique (default ssao+shadow-volume)"
    )
    args = ap.parse_args(argv)
    from shadow_addon.core.view import parse_size

    width, height = parse_size(args.size)

    import bpy
    import gpu
    import numpy as np

    import shadow_addon.blender as addon
    from shadow_addon.blender import overlay
    from shadow_addon.core import gpu_util
    from shadow_addon.core.gpu_context import ensure_gpu
    from shadow_addon.output import files
    from shadow_addon.render.renderer import to_srgb8

    ensure_gpu()
    addon.register()
    try:
        for o in list(bpy.data.objects):
            bpy.data.objects.remove(o)
        bpy.ops.shadowtk.add_demo_scene()
        scene = bpy.context.scene
        scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = width, height, 100
        settings = scene.shadow_toolkit
        settings.technique = args.technique
        settings.overlay = True

        # Blender's Solid shading, as the viewport's colour buffer holds it
        scene.render.engine = "BLENDER_WORKBENCH"
        shading = scene.display.shading
        shading.light, shading.color_type, shading.show_shadows = "STUDIO", "MATERIAL", False
        shading.show_cavity = False
        scene.view_settings.view_transform = "Standard"
        scene.render.dither_intensity = 0.0
        scene.render.image_settings.file_format = "PNG"
        with tempfile.TemporaryDirectory() as tmp:
            scene.render.filepath = os.path.join(tmp, "solid.png")
            bpy.ops.render.render(write_still=True)
            solid8 = files.read_png(scene.render.filepath)
        solid = _srgb_to_linear(solid8[..., :3].astype(np.float32) / 255.0)  # display-linear

        depsgraph = bpy.context.evaluated_depsgraph_get()
        view = [list(r) for r in scene.camera.matrix_world.inverted()]
        proj = [list(r) for r in scene.camera.calc_matrix_camera(depsgraph, x=width, y=height)]

        def draw(mode, fmt):
            tex = gpu.types.GPUTexture((width, height), format=fmt)
            tex.clear(format="FLOAT", value=(0.0, 0.0, 0.0, 0.0))
            fb = gpu.types.GPUFrameBuffer(color_slots=(tex,))
            with fb.bind():
                if not overlay.draw_view(scene, depsgraph, width, height, view, proj, key="pictures", mode=mode):
                    raise SystemExit(f"viewport_pictures: {overlay.STATE.error}")
            return gpu_util.read_framebuffer_layer(fb, width, height, channels=4)

        buf = draw("SHADOWS", "RGBA8")
        shown = solid * (1.0 - buf[..., 3:]) + buf[..., :3]  # Blender's display shader, Standard view
        replace = draw("REPLACE", "RGBA8")
        rendered = draw("ENGINE", "RGBA16F")
        os.makedirs(args.out, exist_ok=True)
        out = {
            "viewport_solid.png": solid8,
            "viewport_shadows.png": to_srgb8(np.concatenate([shown, np.ones_like(shown[..., :1])], axis=-1)),
            "viewport_replace.png": np.concatenate(
                [np.round(replace[..., :3] * 255.0).astype(np.uint8), np.full((height, width, 1), 255, np.uint8)],
                axis=-1,
            ),
            "viewport_rendered.png": to_srgb8(rendered),
        }
        for name, img in out.items():
            files.write_png(os.path.join(args.out, name), img)
            print(os.path.join(args.out, name))
        stats = dict(overlay.STATE.stats)
        print(f"technique {args.technique}, {width}x{height}; overlay stats {stats}")
    finally:
        addon.unregister()
    return 0


if __name__ == "__main__":
    sys.exit(main())
