"""Scenario: the overlay while the user works (see test_interaction.py): orbit (middle-mouse drag), zoom (wheel),
a window resize (through the X server), a second 3D view, Edit Mode with a vertex move, and opening another
.blend with the overlay on.  Every stop saves a screenshot and the overlay's factor for the host to compare."""

import math
import os

import bpy
import numpy as np


def scenario(d):
    area = d.area()
    view = d.region(area)
    bpy.data.objects.remove(bpy.data.objects["Cube"])  # the startup cube would hide the demo's dodecahedron
    with d.override(area):
        bpy.ops.shadowtk.add_demo_scene()
    scene = bpy.context.scene
    scene.view_settings.view_transform = "Standard"
    settings = scene.shadow_toolkit
    settings.overlay = True
    rv3d = area.spaces.active.region_3d
    rv3d.view_distance *= 0.8
    f0 = yield from d.save_frame("start", area)
    stats = d.state.stats
    # orbit: a middle-mouse drag across the view
    rot0, renders0 = rv3d.view_rotation.copy(), stats["renders"] + stats["refines"]
    cx, cy = view.x + view.width // 2, view.y + view.height // 2
    nav0, prep0 = stats["navigate_renders"], stats["prepared"]
    yield from d.drag(cx, cy, cx + 150, cy, steps=6, area=area)  # turntable: the elevation stays
    angle = math.degrees(rot0.rotation_difference(rv3d.view_rotation).angle)
    d.record("orbit_degrees", angle)
    d.record("orbit_navigate_renders", stats["navigate_renders"] - nav0)
    d.record("orbit_prepared", stats["prepared"] - prep0)  # frames the PRE_VIEW handler rendered, POST_VIEW drew
    d.check(angle > 5.0, f"the middle-mouse drag turned the view by {angle:.1f} degrees only")
    f1 = yield from d.save_frame("orbit", area)
    d.record("orbit_full_renders", stats["renders"] + stats["refines"] - renders0)
    d.record("orbit_factor_changed", float(np.abs(f1 - f0).mean()))
    # zoom: three wheel steps towards the scene
    dist0 = rv3d.view_distance
    for _ in range(3):
        yield from d.key("WHEELUPMOUSE", cx, cy)
        yield from d.redraw(area, 1)
    d.record("zoom", [dist0, rv3d.view_distance])
    d.check(rv3d.view_distance < 0.9 * dist0, f"the wheel did not zoom in: {dist0} -> {rv3d.view_distance}")
    yield from d.save_frame("zoom", area)
    # a window resize through the X server (no window manager: xdotool resizes the window itself)
    size0 = (d.window.width, d.window.height, view.width, view.height)
    wid = d.xdotool("search", "--name", "Blender").split()[0]
    d.xdotool("windowsize", wid, "880", "560")
    for _ in range(200):
        if d.window.width == 880:
            break
        yield 0.05
    yield from d.redraw(area, 2)
    d.record("resize", [size0, (d.window.width, d.window.height, view.width, view.height)])
    d.check(d.window.width == 880 and view.width < size0[2], f"the window did not resize: {d.record}")
    yield from d.save_frame("resized", area)
    entry = d.state.views[view.as_pointer()]
    d.check(entry.render_key[:2] == (view.width, view.height), f"the overlay frame is {entry.render_key[:2]}")
    # a second 3D view: split the area; both views get their own overlay frame
    with d.override(area):
        bpy.ops.screen.area_split(direction="VERTICAL", factor=0.5)
    yield from d.redraw(area, 2)
    views = d.areas()
    d.check(len(views) == 2, f"the split made {len(views)} 3D views")
    for a in views:
        yield from d.settle(a)
    d.shot("split")
    keys = [d.region(a).as_pointer() for a in views]
    d.record("split_views", [d.rect(d.region(a)) for a in views])
    d.check(all(k in d.state.views for k in keys), "a 3D view of the split has no overlay frame")
    for i, a in enumerate(views):
        yield from d.save_frame(f"split{i}", a)
    area = max(views, key=lambda a: a.width)
    # Edit Mode: the overlay keeps drawing; moving the vertices moves the shadow
    obj = bpy.data.objects["ShadowTK Dodecahedron"]
    bpy.context.view_layer.objects.active = obj
    with d.override(area):
        bpy.ops.object.mode_set(mode="EDIT")
        bpy.ops.mesh.select_all(action="SELECT")
    e0 = yield from d.save_frame("edit", area)
    import bmesh

    bm = bmesh.from_edit_mesh(obj.data)  # lift the vertices by one object radius
    for v in bm.verts:
        v.co.z += 1.7
    bmesh.update_edit_mesh(obj.data)
    e1 = yield from d.save_frame("edit_moved", area)
    d.record("edit_factor_changed", float(np.abs(e1 - e0).mean()))
    d.check(bpy.context.mode == "EDIT_MESH", f"not in Edit Mode: {bpy.context.mode}")
    with d.override(area):
        bpy.ops.object.mode_set(mode="OBJECT")
    # another .blend with the overlay on: save this one (moved), then the original scene, open the first again
    moved = os.path.join(d.out, "moved.blend")
    bpy.ops.wm.save_as_mainfile(filepath=moved, copy=True)
    obj.location.z += 2.0
    yield from d.save_frame("before_load", d.area())
    bpy.ops.wm.open_mainfile(filepath=moved)
    yield 0.5
    area = d.area()
    d.check(bpy.context.scene.shadow_toolkit.overlay, "the loaded file's overlay is off")
    loaded = yield from d.save_frame("loaded", area)
    d.record("load_state_error", d.state.error)
    d.record("loaded_vs_edit_moved", float(np.abs(loaded - e1).mean()) if loaded.shape == e1.shape else None)
