"""Scenario: each Live Overlay mode over Solid and Material Preview, and Rendered shading through the toolkit's
engine, in one window (see test_overlay.py).  For every overlay screenshot the overlay's own frame (the shadow
factor or the picture the renderer made for this region, read inside the view's draw) is saved beside it, so the
host compares the screen with what the offscreen tests check against the ray-traced oracle."""

import subprocess

import bpy


def scenario(d):
    area = d.area()
    view = d.region(area)
    space = area.spaces.active
    scene = bpy.context.scene
    bpy.data.objects.remove(bpy.data.objects["Cube"])  # the startup cube would hide the demo's dodecahedron
    with d.override(area):
        bpy.ops.shadowtk.add_demo_scene()
    settings = scene.shadow_toolkit
    scene.view_settings.view_transform = "Standard"  # Rendered shading then shows the PNG's bytes
    scene.eevee.taa_samples = 1  # Material Preview: one sample, so two screenshots of one view are equal
    rv3d = space.region_3d
    rv3d.view_distance *= 0.8
    yield from d.redraw(area, 2)
    for shading in ("SOLID", "MATERIAL"):
        space.shading.type = shading
        settings.overlay_mode = "SHADOWS"
        yield from d.save_frame(f"{shading}_SHADOWS", area, stable=shading == "MATERIAL")
        settings.overlay_mode = "REPLACE"
        yield from d.save_frame(f"{shading}_REPLACE", area, what="srgb", plain=False, stable=shading == "MATERIAL")
    d.record("overlay_stats", dict(d.state.stats))
    # Rendered shading through the toolkit's engine: the overlay steps aside, Blender's overlays stay on top
    settings.overlay = False
    scene.render.engine = "SHADOW_TOOLKIT"
    space.shading.type = "RENDERED"
    yield from d.settle(area)
    yield from d.stable(area, name="RENDERED")
    d.shot("RENDERED", view=d.rect(view))
    space.overlay.show_overlays = False
    yield from d.settle(area)
    d.shot("RENDERED_bare", view=d.rect(view))
    space.overlay.show_overlays = True
    d.record("engine_key_in_views", any(isinstance(k, tuple) and k[0] == "engine" for k in d.state.views))
    # the README's picture: Shadows over Blender over Solid, the sidebar's Shadows tab open
    space.shading.type = "SOLID"
    settings.overlay = True
    settings.overlay_mode = "SHADOWS"
    space.show_region_ui = True
    yield from d.redraw(area, 2)
    d.region(area, "UI").active_panel_category = "Shadows"
    yield from d.settle(area)
    d.shot("readme")
    # small enough for the README: 1024x640, 64 colours
    small = ["convert", f"{d.out}/readme.png", "-colors", "64", "-strip", f"{d.out}/readme_small.png"]
    subprocess.run(small, check=True, timeout=60)
