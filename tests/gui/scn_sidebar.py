"""Scenario: the sidebar's Shadows tab and its buttons, clicked (see test_sidebar.py)."""

import bpy

MENU, TOOL, BLUE = (40, 40, 40), (84, 84, 84), (71, 114, 179)
"""Blender 4.3's default theme: dropdown menu, operator button, active toggle/slider."""


def scenario(d):
    area = d.area()
    view = d.region(area)
    cx, cy = view.x + view.width // 3, view.y + view.height // 2
    yield from d.redraw(area, 2)
    # N over the 3D view opens the sidebar
    yield from d.key("N", cx, cy)
    yield from d.redraw(area, 2)
    ui = d.region(area, "UI")
    d.check(ui.width > 100, f"N did not open the sidebar (its width is {ui.width})")
    d.record("categories_before", ui.active_panel_category)
    # click down the tab strip at the sidebar's right edge until the Shadows tab is active
    tab_x = ui.x + ui.width - 9
    clicks = []
    for y in range(ui.y + ui.height - 12, ui.y + ui.height // 4, -12):
        yield from d.click(tab_x, y)
        yield from d.redraw(area, 1)
        clicks.append((y, ui.active_panel_category))
        if ui.active_panel_category == "Shadows":
            break
    d.record("tab_clicks", clicks)
    d.check(ui.active_panel_category == "Shadows", f"no click on the tab strip opened Shadows: {clicks}")
    yield from d.redraw(area, 2)
    d.shot("tab")
    img = d.grab()
    menus, tools = d.bands(img, ui, MENU), d.bands(img, ui, TOOL)
    d.record("bands", {"menu": menus, "tool": tools})
    d.check(len(menus) >= 1 and len(tools) >= 5, f"the Shadows panel's widgets were not found: {menus} {tools}")
    settings = bpy.context.scene.shadow_toolkit
    n_objects = len(bpy.data.objects)
    # Add Demo Scene: third operator button from the bottom (Add Demo Scene, Add Checker Floor, Import OBJ)
    demo = tools[-3]
    yield from d.click(ui.x + ui.width // 2, demo[2])
    yield from d.redraw(area, 2)
    names = sorted(o.name for o in bpy.data.objects)
    d.record("objects_after_demo", names)
    d.check("ShadowTK Dodecahedron" in names, f"clicking Add Demo Scene added no demo scene: {names}")
    d.record("added", len(bpy.data.objects) - n_objects)
    # undo (ctrl+Z over the view) takes the demo scene back, redo (shift+ctrl+Z) brings it again
    yield from d.key("Z", cx, cy, ctrl=True)
    yield from d.redraw(area, 2)
    undone = sorted(o.name for o in bpy.data.objects)
    d.record("objects_after_undo", undone)
    d.check(not any(n.startswith("ShadowTK") for n in undone), f"ctrl+Z left the demo scene: {undone}")
    yield from d.key("Z", cx, cy, ctrl=True, shift=True)
    yield from d.redraw(area, 2)
    d.check("ShadowTK Dodecahedron" in bpy.data.objects, "shift+ctrl+Z did not bring the demo scene back")
    settings = bpy.context.scene.shadow_toolkit  # undo and redo replace the scene datablock
    yield from d.redraw(area, 2)
    d.shot("demo")
    # Live Overlay: the toggle below the technique menu, off (grey) -> on (blue)
    d.check(not settings.overlay, "the overlay is on before its toggle was clicked")
    toggle = next(b for b in tools if b[0] < menus[0][1] and b[0] > menus[0][1] - 40)
    yield from d.click(ui.x + ui.width // 4, toggle[2])
    yield from d.settle(area)
    d.check(settings.overlay, "clicking Live Overlay did not turn it on")
    d.shot("overlay_on", technique=settings.technique)
    d.record("renders_on", dict(d.state.stats))
    img = d.grab()
    blues = d.bands(img, ui, BLUE)
    d.record("blue", blues)
    # the technique menu: a click opens it, a click on the item below the current one picks it
    before = settings.technique
    menu = d.bands(img, ui, MENU)[0]
    mx = ui.x + int(ui.width * 0.7)
    yield from d.click(mx, menu[2])
    yield from d.redraw(area, 1)
    yield 0.3
    d.shot("menu_open")
    # the open menu highlights the current item (a new blue band); the next item is one item lower
    opened = [b for b in d.bands(d.grab(), ui, BLUE, x0=0.35, x1=0.85) if b not in blues]
    d.record("menu_highlight", opened)
    d.check(len(opened) == 1, f"the technique menu did not open with one highlighted item: {opened}")
    top, bottom, centre = opened[0]
    yield from d.click(mx, centre - (top - bottom + 5))
    yield from d.settle(area)
    d.record("technique", [before, settings.technique])
    d.check(
        (before, settings.technique) == ("shadow-map", "shadow-volume"),
        f"clicking the item below Shadow Map picked {settings.technique}",
    )
    d.shot("technique_changed", technique=settings.technique)
    # Live Overlay off again: the toggle is blue now
    img = d.grab()
    blues = d.bands(img, ui, BLUE)
    toggle = next(b for b in blues if b[0] < menu[1] and b[0] > menu[1] - 40)
    yield from d.click(ui.x + ui.width // 4, toggle[2])
    yield from d.redraw(area, 2)
    d.check(not settings.overlay, "clicking Live Overlay again did not turn it off")
    d.shot("overlay_off")
