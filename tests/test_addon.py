"""The Blender extension as a user gets it: built zip, installed in an isolated user folder, then driven.

Blender reads ``BLENDER_USER_RESOURCES`` when ``bpy`` starts, so the checks run in one
child process (this file run as a script with ``--child``; a bpy start costs seconds on
this machine, so every check shares it).  The child installs the zip with
``extensions.package_install_files`` (the Preferences > Install from Disk path), drives
the add-on through ``bpy.ops`` and its installed modules, and writes what it saw to a
JSON file; the tests below assert on that record.  Images are small (160x120).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import known_defects
import numpy as np
import pytest
from conftest import no_error, png16, recorder

pytestmark = pytest.mark.lts  # also on the LTS releases of the version matrix

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
W, H = 160, 120
CYCLES = 100
"""Disable/enable cycles of the installed add-on: nothing may be left behind by any of them."""
PKG = "bl_ext.user_default.shadow_toolkit"


# -- the child process ------------------------------------------------------------------------------


def _child(zip_path: str, out_dir: str, assets: str) -> None:  # noqa: C901 - one scripted session
    import importlib
    import warnings

    import bpy

    # as pyproject.toml does for the suite: what Blender deprecates must not be used by the installed add-on
    warnings.filterwarnings("error", category=DeprecationWarning, module=PKG.replace(".", r"\."))
    rec: dict = {"errors": {}}

    check = recorder(rec)

    def run_op(op, **kw):
        """Call an operator; ``(result, error message or None)``."""
        try:
            return op(**kw), None
        except RuntimeError as exc:
            return None, str(exc)

    window = bpy.context.window_manager.windows[0]

    def undo_ctx():
        return bpy.context.temp_override(window=window, screen=window.screen)

    def counts():
        return {"objects": len(bpy.data.objects), "meshes": len(bpy.data.meshes), "lights": len(bpy.data.lights)}

    assert bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True) == {
        "FINISHED"
    }
    rec["enabled"] = PKG in bpy.context.preferences.addons
    blender = importlib.import_module(PKG + ".shadow_addon.blender")
    props = importlib.import_module(PKG + ".shadow_addon.blender.properties")
    overlay = importlib.import_module(PKG + ".shadow_addon.blender.overlay")
    state = importlib.import_module(PKG + ".shadow_addon.blender.state")
    registry = importlib.import_module(PKG + ".shadow_addon.render.registry").REGISTRY
    files = importlib.import_module(PKG + ".shadow_addon.output.files")
    rec["from_install"] = blender.__file__.startswith(os.environ["BLENDER_USER_RESOURCES"])
    # register() made no GPU context and no renderer (the overlay's first draw does)
    rec["gpu_after_register"] = importlib.import_module(PKG + ".shadow_addon.core.gpu_context")._READY
    rec["renderers_after_register"] = len(state.STATE.renderers)

    def S():  # noqa: N802 - undo and re-enabling replace the scene's Python object: fetch it each time
        return bpy.context.scene

    def ST():  # noqa: N802
        return bpy.context.scene.shadow_toolkit

    @check("properties")
    def _():
        rec["registry"] = sorted(registry)
        rec["technique_items"] = [i.identifier for i in ST().bl_rna.properties["technique"].enum_items]
        missing = []
        for name, cls in registry.items():
            group = props.technique_group(ST(), name)
            for key in cls.defaults:
                spec = props.technique_specs(name).get(key)
                if group is None or spec is None or not hasattr(group, spec["prop"]):
                    missing.append(f"{name}.{key}")
        rec["missing_settings"] = missing
        rec["settings_equal_defaults"] = {  # a Blender scene's defaults: the settings' blender_default where given
            name: props.technique_settings(ST())[name]
            == {
                s.key: s.default if s.blender_default is None else s.blender_default
                for s in cls.SETTINGS
                if s.default is not None
            }
            for name, cls in registry.items()
        }
        tips = []
        for name in registry:
            group = props.technique_group(ST(), name)
            for p in group.bl_rna.properties:
                if p.identifier not in ("rna_type", "name") and len(p.description) < 10:
                    tips.append(f"{name}.{p.identifier}")
        rec["short_tooltips"] = tips

    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    S().render.resolution_x, S().render.resolution_y, S().render.resolution_percentage = W, H, 100

    @check("bad_input_empty")
    def _():
        before = counts()
        rec["no_camera"] = run_op(bpy.ops.shadowtk.render_image)[1]
        cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
        S().collection.objects.link(cam)
        S().camera = cam
        rec["empty_scene"] = run_op(bpy.ops.shadowtk.render_image)[1]
        bpy.context.view_layer.objects.active = cam
        rec["non_mesh"] = run_op(bpy.ops.shadowtk.check_mesh)[1]
        bad = os.path.join(out_dir, "broken.obj")
        with open(bad, "w") as fh:
            fh.write("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
        rec["broken_obj"] = run_op(bpy.ops.shadowtk.import_obj, filepath=bad)[1]
        bpy.data.objects.remove(cam)
        bpy.data.cameras.remove(bpy.data.cameras["cam"])
        rec["unchanged_after_bad_input"] = counts() == before
        rec["no_render_image"] = "Shadow Toolkit Render" not in bpy.data.images

    @check("undo")
    def _():
        # Background Blender pushes no undo step after an operator (the UI does, for UNDO
        # operators): push them by hand the way the UI would, then undo through ed.undo.
        ops_mod = importlib.import_module(PKG + ".shadow_addon.blender.operators")
        rec["undo_flags"] = {
            n: "UNDO" in getattr(ops_mod, n).bl_options
            for n in ("SHADOWTK_OT_add_checker_floor", "SHADOWTK_OT_add_demo_scene", "SHADOWTK_OT_import_obj")
        }
        with undo_ctx():
            bpy.ops.ed.undo_push(message="start")
            base = counts()
            bpy.ops.shadowtk.add_checker_floor()
            bpy.ops.ed.undo_push(message="Checker Floor")
            rec["floor_added"] = counts()["objects"] - base["objects"]
            rec["floor_checker"] = bpy.context.active_object.shadow_toolkit_checker
            bpy.ops.shadowtk.add_demo_scene()
            bpy.ops.ed.undo_push(message="Demo Scene")
            rec["demo_added"] = counts()["objects"] - base["objects"] - 1
            rec["demo_camera"] = S().camera.name if S().camera else None
            bpy.ops.ed.undo()
            rec["after_one_undo"] = counts()["objects"] - base["objects"]
            rec["camera_after_undo"] = bpy.context.scene.camera.name if bpy.context.scene.camera else None
            bpy.ops.ed.undo()
            rec["after_two_undos"] = counts()["objects"] - base["objects"]

    @check("import")
    def _():
        before = len(bpy.data.objects)
        res, err = run_op(bpy.ops.shadowtk.import_obj, filepath=os.path.join(assets, "spot.obj"))
        obj = bpy.context.active_object
        rec["import"] = {"result": list(res or []), "error": err, "added": len(bpy.data.objects) - before}
        rec["import_triangles"] = len(obj.data.polygons)
        rec["import_dims"] = [float(v) for v in obj.dimensions]
        raw = importlib.import_module(PKG + ".shadow_addon.core.mesh").load_obj(
            os.path.join(assets, "spot.obj"), keep_axes=True
        )[0]
        lo, hi = raw.bounds
        rec["raw_extent"] = [float(v) for v in hi - lo]
        # Check Mesh on a closed mesh selects nothing; on a cube with a face removed, its 4 rim edges
        bpy.ops.shadowtk.check_mesh()
        bpy.ops.object.mode_set(mode="OBJECT")
        rec["closed_selected"] = sum(e.select for e in obj.data.edges)
        bpy.data.objects.remove(obj)
        bpy.ops.mesh.primitive_cube_add()
        cube = bpy.context.active_object
        import bmesh

        bm = bmesh.new()
        bm.from_mesh(cube.data)
        bm.faces.ensure_lookup_table()
        bmesh.ops.delete(bm, geom=[bm.faces[0]], context="FACES_ONLY")
        bm.to_mesh(cube.data)
        bm.free()
        res, err = run_op(bpy.ops.shadowtk.check_mesh)
        rec["open_mode"] = bpy.context.mode
        bpy.ops.object.mode_set(mode="OBJECT")
        rec["open_selected"] = sum(e.select for e in cube.data.edges)
        rec["open_report"] = err
        bpy.data.objects.remove(cube)

    # the demo scene the rest of the session renders
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    bpy.ops.shadowtk.add_demo_scene()
    ST().technique = "shadow-map"

    @check("cli_reference")
    def _():
        # the command line (not in the zip: the checkout's scripts/render.py in its own process), with the
        # shadow-map filter a Blender scene defaults to
        for tech, extra in (("none", []), ("shadow-map", ["--sm-filter", "pcss"])):
            argv = [sys.executable, os.path.join(ROOT, "scripts", "render.py"), "--size", f"{W}x{H}"]
            argv += ["--technique", tech, "--out", out_dir, "--quiet", *extra]
            rec[f"cli_{tech}"] = subprocess.run(argv, capture_output=True, text=True).returncode

    @check("render_image")
    def _():
        ST().save_render = True
        ST().render_path = os.path.join(out_dir, "render_image.png")
        res, err = run_op(bpy.ops.shadowtk.render_image)
        rec["render_image"] = {"result": list(res or []), "error": err}
        img = bpy.data.images["Shadow Toolkit Render"]
        px = np.empty(W * H * 4, np.float32)
        img.pixels.foreach_get(px)
        np.save(os.path.join(out_dir, "render_image_pixels.npy"), px.reshape(H, W, 4)[::-1])
        ST().technique = "none"
        ST().render_path = os.path.join(out_dir, "render_image_none.png")
        run_op(bpy.ops.shadowtk.render_image)
        ST().technique = "shadow-map"
        ST().save_render = False
        # an "automatic" (None-default) setting typed as a list, then as nonsense
        spec = props.technique_specs("shadow-map").get("light_sizes")
        if spec is not None:
            group = props.technique_group(ST(), "shadow-map")
            setattr(group, spec["use"], True)
            setattr(group, spec["prop"], "1024, 512, 1024")
            rec["auto_list"] = props.technique_settings(ST(), ("shadow-map",))["shadow-map"]["light_sizes"]
            rec["auto_list_render"] = run_op(bpy.ops.shadowtk.render_image)[1]
            setattr(group, spec["prop"], "lots")
            rec["auto_bad_render"] = run_op(bpy.ops.shadowtk.render_image)[1]
            setattr(group, spec["use"], False)

    @check("compare")
    def _():
        res, err = run_op(bpy.ops.shadowtk.compare_reference, scale=1.0)
        rec["compare"] = {"result": list(res or []), "error": err}
        img = bpy.data.images["Shadow Toolkit Error"]
        rec["compare_figures"] = json.loads(img["figures"])
        rec["heat_size"] = list(img.size)

    @check("compare_ao_and_lights")
    def _():
        ST().technique = "ssao"
        res, err = run_op(bpy.ops.shadowtk.compare_reference, scale=0.5)
        rec["compare_ao"] = {"error": err, "figures": json.loads(bpy.data.images["Shadow Toolkit Error"]["figures"])}
        ST().technique = "shadow-map"

    @check("lights")
    def _():
        sync_mod = importlib.import_module(PKG + ".shadow_addon.bridge.sync")
        depsgraph = bpy.context.evaluated_depsgraph_get()
        rec["lights_all"] = len(sync_mod.scene_from_blender(S(), depsgraph).lights)
        bpy.data.objects["ShadowTK Light 2"].shadow_toolkit_use = False
        rec["lights_one_off"] = len(sync_mod.scene_from_blender(S(), depsgraph).lights)
        bpy.data.objects["ShadowTK Light 2"].shadow_toolkit_use = True
        for i in (1, 2, 3):  # no light takes part: an ambient-only image and a warning, not an error
            bpy.data.objects[f"ShadowTK Light {i}"].shadow_toolkit_use = False
        res, err = run_op(bpy.ops.shadowtk.render_image)
        rec["no_lights"] = {
            "result": list(res or []),
            "error": err,
            "warnings": json.loads(bpy.data.images["Shadow Toolkit Render"]["shadow_toolkit"])["warnings"],
        }
        for i in (1, 2, 3):
            bpy.data.objects[f"ShadowTK Light {i}"].shadow_toolkit_use = True

    @check("overlay")
    def _():
        import gpu

        dodeca = bpy.data.objects["ShadowTK Dodecahedron"]

        def draw(tag, key=1, w=W, h=H):
            cam = S().camera
            depsgraph = bpy.context.evaluated_depsgraph_get()
            view = [list(r) for r in cam.matrix_world.inverted()]
            proj = [list(r) for r in cam.calc_matrix_camera(depsgraph, x=w, y=h)]
            off = gpu.types.GPUOffScreen(w, h)
            with off.bind():
                ok = overlay.draw_view(S(), depsgraph, w, h, view, proj, key=key)
            buf = off.texture_color.read()
            img = np.asarray(buf).ravel(order="F").reshape(buf.dimensions).copy()[::-1]  # row 0 at the top
            off.free()
            np.save(os.path.join(out_dir, f"overlay_{tag}.npy"), img)
            stats = dict(state.STATE.resources.stats) if state.STATE.resources else {}
            return {
                "ok": ok,
                "error": state.STATE.error,
                "stats": stats,
                "reads": state.STATE.sync.stats["mesh_reads"],
            }

        ST().overlay = True
        ST().overlay_mode = "REPLACE"  # the toolkit's own picture: compared with scripts/render.py's PNG
        rec["overlay_first"] = draw("first")
        rec["overlay_idle"] = draw("idle")
        rec["overlay_second_view"] = draw("second_view", key=2, w=96, h=72)  # another 3D view, another size
        rec["overlay_first_again"] = draw("first_again")
        rec["overlay_renderers"] = len(state.STATE.renderers)
        dodeca.data.vertices[0].co.z += 0.3  # an edit: one vertex of the dodecahedron moves
        dodeca.data.update()
        bpy.context.view_layer.update()
        rec["overlay_edit"] = draw("edit")
        rec["overlay_edit_idle"] = draw("edit_idle")
        dodeca.location.x += 0.2  # a transform: no mesh is re-read, the image changes
        bpy.context.view_layer.update()
        rec["overlay_move"] = draw("move")
        light = bpy.data.objects["ShadowTK Light 1"]
        light.data.color = (0.2, 0.2, 1.0)  # a light edit: new pixels, nothing rebuilt or re-read
        bpy.context.view_layer.update()
        rec["overlay_light"] = draw("light")
        light.data.color = (1.0, 0.45, 0.35)
        dodeca.location.x -= 0.2
        dodeca.data.vertices[0].co.z -= 0.3
        dodeca.data.update()
        bpy.context.view_layer.update()
        # deleting an object while the overlay is on, then a huge mesh: a clear message, no exception
        floor = bpy.data.objects["ShadowTK Floor"]
        bpy.data.objects.remove(floor)
        rec["overlay_deleted"] = draw("deleted")
        bpy.ops.mesh.primitive_grid_add(x_subdivisions=710, y_subdivisions=710, size=2)
        os.environ["SHADOW_TOOLKIT_GPU_MEMORY_MB"] = "64"  # a GPU that cannot hold the million triangles
        rec["overlay_huge"] = draw("huge")
        rec["huge_render"] = run_op(bpy.ops.shadowtk.render_image)[1]
        del os.environ["SHADOW_TOOLKIT_GPU_MEMORY_MB"]
        bpy.data.objects.remove(bpy.context.active_object)
        with undo_ctx():
            bpy.ops.ed.undo_push(message="x")
            bpy.ops.shadowtk.add_checker_floor()
            bpy.ops.ed.undo_push(message="y")
            bpy.ops.ed.undo()
        rec["overlay_after_undo"] = draw("after_undo")
        ST().overlay = False

    @check("panels")
    def _():
        # the panels' draw() with a layout that records calls: nothing raises, and the mesh
        # report is computed once per geometry change, not on every redraw
        class Layout:
            def __init__(self, calls):
                self.calls = calls

            def __getattr__(self, name):
                def call(*args, **kwargs):
                    self.calls.append((name, args, kwargs))
                    return Layout(self.calls)

                return call

        panel_mod = importlib.import_module(PKG + ".shadow_addon.blender.panels")

        def draw_all():
            calls = []
            for cls in panel_mod.build_classes():
                holder = type("Holder", (), {})()
                holder.layout = Layout(calls)
                cls.draw(holder, bpy.context)
            return calls

        dodeca = bpy.data.objects["ShadowTK Dodecahedron"]
        bpy.context.view_layer.objects.active = dodeca
        state.REPORTS.clear()
        start = state.REPORTS.stats["reports_computed"]
        calls = draw_all()
        draw_all()
        rec["panel_reports_idle"] = state.REPORTS.stats["reports_computed"] - start
        rec["panel_labels"] = [k.get("text") for n, a, k in calls if n == "label"]
        rec["panel_props"] = sorted({a[1] for n, a, k in calls if n == "prop" and len(a) > 1})
        ST().overlay = True  # the overlay's rows: its mode, one line per mode, the navigation resolution
        on_calls = draw_all()
        ST().overlay = False
        rec["panel_overlay_props"] = sorted({a[1] for n, a, k in on_calls if n == "prop" and len(a) > 1})
        rec["panel_overlay_labels"] = [k.get("text") for n, a, k in on_calls if n == "label"]
        dodeca.data.vertices[0].co.z += 0.01
        dodeca.data.update()
        bpy.context.view_layer.update()
        draw_all()
        rec["panel_reports_after_edit"] = state.REPORTS.stats["reports_computed"] - start
        panels_mod = importlib.import_module(PKG + ".shadow_addon.blender.panels")
        panels_mod.REPORT_AUTO_TRIANGLES = 10  # the dodecahedron's 36 triangles are now "large": a button, no work
        state.REPORTS.clear()
        calls = draw_all()
        rec["panel_large_computed"] = state.REPORTS.stats["reports_computed"] - start - 2
        rec["panel_large_button"] = any(n == "operator" and a and a[0] == "shadowtk.mesh_report" for n, a, k in calls)
        panels_mod.REPORT_AUTO_TRIANGLES = 500_000
        dodeca.data.vertices[0].co.z -= 0.01
        dodeca.data.update()
        bpy.context.view_layer.update()

    @check("engine")
    def _():
        bpy.ops.shadowtk.add_checker_floor()
        dodeca = bpy.data.objects["ShadowTK Dodecahedron"]
        S().frame_start, S().frame_end = 1, 2
        start = dodeca.location.copy()
        dodeca.keyframe_insert("location", frame=1)
        dodeca.location.x += 0.6
        dodeca.keyframe_insert("location", frame=2)
        S().frame_set(1)
        ST().save_render = True
        ST().render_path = os.path.join(out_dir, "engine_reference.png")
        bpy.ops.shadowtk.render_image()
        ST().save_render = False
        S().render.engine = "SHADOW_TOOLKIT"
        S().view_settings.view_transform = "Standard"  # plain sRGB, as the PNGs of render.py
        S().render.dither_intensity = 0.0
        S().render.image_settings.file_format = "PNG"
        S().render.filepath = os.path.join(out_dir, "anim_")
        bpy.ops.render.render(animation=True)
        rec["anim_files"] = sorted(f for f in os.listdir(out_dir) if f.startswith("anim_"))
        rec["anim_start"] = list(start)

    @check("file_load")
    def _():
        ST().overlay = True
        path = os.path.join(out_dir, "scene.blend")
        bpy.ops.wm.save_as_mainfile(filepath=path)
        bpy.ops.wm.open_mainfile(filepath=path)
        rec["load_armed"] = "draw" in overlay._HANDLES
        rec["load_sync_cleared"] = len(state.STATE.sync) == 0
        import gpu

        depsgraph = bpy.context.evaluated_depsgraph_get()
        cam = S().camera
        view = [list(r) for r in cam.matrix_world.inverted()]
        proj = [list(r) for r in cam.calc_matrix_camera(depsgraph, x=W, y=H)]
        off = gpu.types.GPUOffScreen(W, H)
        with off.bind():
            rec["load_draw_ok"] = overlay.draw_view(S(), depsgraph, W, H, view, proj, key=1)
        off.free()
        ST().overlay = False

    @check("cycles")
    def _():
        import addon_utils

        leftovers, seen, armed = [], [], []
        for _i in range(CYCLES):
            addon_utils.disable(PKG, default_set=True)
            mod = sys.modules.get(PKG + ".shadow_addon.blender.overlay")
            seen.append(mod is not None)
            if mod is not None and bpy.app.timers.is_registered(mod._refine_timer):
                leftovers.append("timer:refine")
            gu_mod = sys.modules.get(PKG + ".shadow_addon.core.gpu_util")
            held = {k: v for k, v in (gu_mod.cached_objects() if gu_mod else {}).items() if v}
            leftovers += [f"gpu:{k}={v}" for k, v in held.items()]
            left = [n for n in dir(bpy.types) if n.startswith("SHADOWTK")]
            left += [
                f"{h}:{f.__name__}"
                for h in ("depsgraph_update_post", "load_post", "undo_post", "redo_post")
                for f in getattr(bpy.app.handlers, h)
                if "shadow_toolkit" in getattr(f, "__module__", "")
            ]
            left += [f"draw:{k}" for k in (mod._HANDLES if mod else {})]
            left += ["Scene.shadow_toolkit"] if hasattr(bpy.types.Scene, "shadow_toolkit") else []
            left += [
                f"menu:{m}"
                for m in ("TOPBAR_MT_file_import", "VIEW3D_MT_add", "TOPBAR_MT_render", "VIEW3D_MT_object")
                for f in getattr(bpy.types, m)._dyn_ui_initialize()
                if "shadow_toolkit" in getattr(f, "__module__", "")
            ]
            leftovers += left
            addon_utils.enable(PKG, default_set=True)
            if not hasattr(bpy.types.Scene, "shadow_toolkit"):
                leftovers.append("not re-enabled")
            mod = sys.modules.get(PKG + ".shadow_addon.blender.overlay")
            armed.append(bool(mod and "draw" in mod._HANDLES))
        rec["cycle_leftovers"] = leftovers
        rec["cycle_module_seen"] = all(seen) and len(seen) == CYCLES
        rec["cycle_rearmed"] = all(armed) and len(armed) == CYCLES
        rec["engine_listed"] = "SHADOW_TOOLKIT" in [
            getattr(e, "bl_idname", None) for e in bpy.types.RenderEngine.__subclasses__()
        ]

    @check("viewport")
    def _():  # noqa: C901 - one scripted viewport session
        import gpu

        # the add-on was re-enabled by the cycles above: its modules are new objects
        ov = importlib.import_module(PKG + ".shadow_addon.blender.overlay")
        st = importlib.import_module(PKG + ".shadow_addon.blender.state")
        gu = importlib.import_module(PKG + ".shadow_addon.core.gpu_util")
        eng = importlib.import_module(PKG + ".shadow_addon.blender.engine")
        pr = importlib.import_module(PKG + ".shadow_addon.blender.properties")
        rq = importlib.import_module(PKG + ".shadow_addon.blender.request")
        Renderer = importlib.import_module(PKG + ".shadow_addon.render.renderer").Renderer  # noqa: N806
        for o in list(bpy.data.objects):
            bpy.data.objects.remove(o)
        bpy.ops.shadowtk.add_demo_scene()
        ST().technique = "shadow-map"
        ST().overlay = True
        ST().overlay_opacity = 1.0
        ST().navigate_scale = 0.5
        rec["default_mode"] = pr.OVERLAY_MODES[0][0]
        rec["mode_items"] = [i.identifier for i in ST().bl_rna.properties["overlay_mode"].enum_items]
        depsgraph = bpy.context.evaluated_depsgraph_get()
        cam = S().camera
        view = [list(r) for r in cam.matrix_world.inverted()]
        proj = [list(r) for r in cam.calc_matrix_camera(depsgraph, x=W, y=H)]

        def passes():
            return sum(sum(r.passes_run.values()) for r in st.STATE.renderers.values())

        def draw(tag, mode, key, overlay_in=None, v=view, fmt="RGBA8"):
            """draw_view into a framebuffer holding ``overlay_in`` (row 0 at the top); its pixels after."""
            init = overlay_in if overlay_in is not None else np.zeros((H, W, 4), np.float32)
            data = np.ascontiguousarray(init[::-1]).ravel()  # textures start at the bottom row
            tex = gpu.types.GPUTexture((W, H), format=fmt, data=gpu.types.Buffer("FLOAT", data.size, data.tolist()))
            fb = gpu.types.GPUFrameBuffer(color_slots=(tex,))
            p0, s0 = passes(), dict(st.STATE.stats)
            with fb.bind():
                ok = ov.draw_view(S(), bpy.context.evaluated_depsgraph_get(), W, H, v, proj, key=key, mode=mode)
            out = gu.read_framebuffer_layer(fb, W, H, channels=4)
            np.save(os.path.join(out_dir, f"vp_{tag}.npy"), out)
            ran = {k: v - s0.get(k, 0) for k, v in st.STATE.stats.items() if v != s0.get(k, 0)}
            return {"ok": ok, "error": st.STATE.error, "passes": passes() - p0, "stats": ran}

        # Blender's overlay buffer as the POST_VIEW handler finds it: empty, an opaque outline band and a
        # grid line at half alpha (premultiplied), drawn by Blender's overlay engine before the handler
        ov_in = np.zeros((H, W, 4), np.float32)
        ov_in[50:53, :] = (1.0, 0.5, 0.0, 1.0)
        ov_in[:, 40] = (0.1, 0.1, 0.1, 0.5)
        np.save(os.path.join(out_dir, "vp_overlay_in.npy"), ov_in)
        rec["vp_shadows"] = draw("shadows", "SHADOWS", "vp", ov_in)
        rec["vp_shadows_idle"] = draw("shadows_idle", "SHADOWS", "vp", ov_in)
        ST().overlay_opacity = 0.5  # how it draws, not what: no pass
        rec["vp_half"] = draw("half", "SHADOWS", "vp")
        ST().overlay_opacity = 1.0
        rec["vp_replace"] = draw("replace", "REPLACE", "vp")
        # the reference frames, rendered apart from the overlay: with shadows, and lit only
        req = rq.build(S(), bpy.context.evaluated_depsgraph_get(), size=(W, H), view_matrices=(view, proj))
        with Renderer() as r:
            np.save(os.path.join(out_dir, "vp_ref_shaded.npy"), req.render(r).color)
            np.save(os.path.join(out_dir, "vp_ref_lit.npy"), r.render(req.scene, req.view, "none").color)
        # the view moves: a reduced frame, then the same view again refines it to full size
        moved = [list(row) for row in view]
        moved[0][3] += 0.15
        rec["vp_moved"] = draw("moved", "SHADOWS", "vp", v=moved)
        nav_tex = st.STATE.renderers[("vp", "navigate")].factor_texture
        rec["vp_moved_size"] = [nav_tex.width, nav_tex.height]
        rec["vp_moved_refine"] = ov.needs_refine("vp")
        rec["vp_refined"] = draw("refined", "SHADOWS", "vp", v=moved)
        rec["vp_refined_refine"] = ov.needs_refine("vp")
        rec["vp_refined_idle"] = draw("refined_idle", "SHADOWS", "vp", v=moved)
        rec["vp_fresh"] = draw("fresh", "SHADOWS", "vp_fresh", v=moved)  # another region, same view
        # a technique setting: a new frame, and the shadow maps' depth pass (kernel-independent) is reused
        tech = st.STATE.renderers["vp"].technique("shadow-map")
        c0 = dict(tech.counters)
        pr.technique_group(ST(), "shadow-map").kernel = 3
        rec["vp_kernel"] = draw("kernel", "SHADOWS", "vp", v=moved)
        rec["vp_kernel_counters"] = {k: v - c0.get(k, 0) for k, v in tech.counters.items()}
        pr.technique_group(ST(), "shadow-map").kernel = 5
        # a depsgraph update (an object moves): a new frame
        bpy.data.objects["ShadowTK Dodecahedron"].location.x += 0.1
        bpy.context.view_layer.update()
        rec["vp_object_moved"] = draw("object_moved", "SHADOWS", "vp", v=moved)
        bpy.data.objects["ShadowTK Dodecahedron"].location.x -= 0.1
        bpy.context.view_layer.update()
        rec["vp_object_back"] = draw("object_back", "SHADOWS", "vp", v=moved)
        # a selection is a depsgraph update of the Scene alone: nothing to render
        bpy.data.objects["ShadowTK Dodecahedron"].select_set(not bpy.data.objects["ShadowTK Dodecahedron"].select_get())
        bpy.context.view_layer.update()
        rec["vp_selected"] = draw("selected", "SHADOWS", "vp", v=moved)
        # hiding an object is one too, but the visible objects changed: a new frame without it
        bpy.data.objects["ShadowTK Dodecahedron"].hide_set(True)
        bpy.context.view_layer.update()
        rec["vp_hidden"] = draw("hidden", "SHADOWS", "vp", v=moved)
        bpy.data.objects["ShadowTK Dodecahedron"].hide_set(False)
        bpy.context.view_layer.update()
        # Rendered shading: the engine's view_draw is overlay.view_draw, which is draw_view in ENGINE mode
        rec["vp_engine"] = draw("engine", "ENGINE", "eng", fmt="RGBA16F")
        rec["vp_engine_idle"] = draw("engine_idle", "ENGINE", "eng", fmt="RGBA16F")
        rec["engine_view_draw_names"] = list(eng.SHADOWTK_RenderEngine.view_draw.__code__.co_names)
        rec["engine_view_update_names"] = list(eng.SHADOWTK_RenderEngine.view_update.__code__.co_names)
        rec["overlay_view_draw_names"] = list(ov.view_draw.__code__.co_names)
        rec["vp_background"] = list(req.scene.background)
        # the refine timer waits while frames are still reduced, then redraws once (background Blender has
        # timers but never runs them: the callback is called by hand)
        st.STATE.last_move = time.monotonic()
        ov.schedule_refine()
        rec["refine_registered"] = bpy.app.timers.is_registered(ov._refine_timer)
        rec["refine_wait"] = ov._refine_timer()
        st.STATE.last_move -= 10.0
        rec["refine_done"] = ov._refine_timer()
        ov.unregister()
        rec["refine_unregistered"] = not bpy.app.timers.is_registered(ov._refine_timer)
        ov.register()
        ST().overlay = False

    repos = [r.module for r in bpy.context.preferences.extensions.repos]
    bpy.ops.preferences.addon_disable(module=PKG)
    bpy.ops.extensions.package_uninstall(repo_index=repos.index("user_default"), pkg_id="shadow_toolkit")
    rec["uninstalled"] = not os.path.exists(
        os.path.join(os.environ["BLENDER_USER_RESOURCES"], "extensions", "user_default", "shadow_toolkit")
    )
    rec["files"] = files.__name__
    with open(os.path.join(out_dir, "record.json"), "w") as fh:
        json.dump(rec, fh, indent=1, default=str)


# -- the tests ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """Build the zip, run the child once, return (record, out_dir)."""
    from conftest import run_installed_child

    proc, out, rec = run_installed_child(__file__, "addon", tmp_path_factory, os.path.join(ROOT, "assets"))
    assert known_defects.exit_status_ok(proc.returncode) and rec is not None, proc.stdout[-4000:] + proc.stderr[-4000:]
    rec["stderr"] = proc.stderr
    return rec, str(out)


def test_installs_from_the_zip_and_exposes_every_setting(session):
    rec, _ = session
    no_error(rec, "properties")
    assert rec["enabled"] and rec["from_install"]
    items = rec["technique_items"]
    assert items[0] == "none" and set(rec["registry"]) <= set(items)
    if {"ssao", "shadow-map"} <= set(rec["registry"]):
        assert "ssao+shadow-map" in items
    assert len({frozenset(i.split("+")) for i in items}) == len(items)  # no combination twice
    assert rec["missing_settings"] == []
    assert all(rec["settings_equal_defaults"].values()), rec["settings_equal_defaults"]
    assert rec["short_tooltips"] == []


def test_register_does_no_gpu_work(session):
    rec, _ = session
    assert rec["gpu_after_register"] is False and rec["renderers_after_register"] == 0


def test_light_selection(session):
    rec, _ = session
    no_error(rec, "lights")
    assert rec["lights_all"] == 3 and rec["lights_one_off"] == 2
    nl = rec["no_lights"]
    assert nl["result"] == ["FINISHED"] and nl["error"] is None and any("no lights" in w for w in nl["warnings"])


def test_compare_ao(session):
    rec, _ = session
    if "ssao" not in rec["registry"]:
        pytest.skip("the ssao technique is not in this checkout")
    no_error(rec, "compare_ao_and_lights")
    ao = rec["compare_ao"]
    assert ao["error"] is None and ao["figures"]["technique"] == "ssao"
    assert ao["figures"]["ao"]["pixels"] > 500 and ao["figures"]["ao"]["mae"] < 0.15


def test_bad_input_reports_and_leaves_the_scene_alone(session):
    rec, _ = session
    no_error(rec, "bad_input_empty")
    assert "no active camera" in rec["no_camera"]
    assert "no visible mesh" in rec["empty_scene"]
    assert "not a mesh" in rec["non_mesh"]
    assert (
        "broken.obj" in rec["broken_obj"] and "line 3: face refers to vertex 7, but the file has 2" in rec["broken_obj"]
    )
    assert rec["unchanged_after_bad_input"] and rec["no_render_image"]
    assert "Traceback" not in rec["stderr"]


def test_add_operators_create_objects_and_undo_restores(session):
    rec, _ = session
    no_error(rec, "undo")
    assert rec["floor_added"] == 1 and rec["floor_checker"] == pytest.approx(0.5)
    assert rec["demo_added"] == 6 and rec["demo_camera"] == "ShadowTK Camera"
    assert all(rec["undo_flags"].values())
    assert rec["after_one_undo"] == 1 and rec["camera_after_undo"] is None  # the demo is gone, the floor stays
    assert rec["after_two_undos"] == 0


def test_import_obj_and_check_mesh(session):
    rec, _ = session
    no_error(rec, "import")
    assert rec["import"]["result"] == ["FINISHED"] and rec["import"]["added"] == 1
    assert rec["import_triangles"] == 5856  # spot.obj, welded (the asset README)
    dims, raw = rec["import_dims"], rec["raw_extent"]
    assert dims == pytest.approx([raw[0], raw[2], raw[1]], rel=1e-5)  # the file's Y (up) is Blender's Z
    assert rec["closed_selected"] == 0
    assert rec["open_mode"] == "EDIT_MESH" and rec["open_selected"] == 4
    assert rec["open_report"] is None  # a warning, not an error


def test_render_image_matches_the_command_line_and_shows_shadows(session):
    rec, out = session
    no_error(rec, "cli_reference")
    no_error(rec, "render_image")
    assert rec["cli_none"] == 0 and rec["cli_shadow-map"] == 0
    assert rec["render_image"]["result"] == ["FINISHED"]
    ours = png16(os.path.join(out, "render_image.png"))
    cli = png16(os.path.join(out, "default_shadow-map.png"))
    assert ours.shape == cli.shape == (H, W, 4)
    # surfaces match the command line's render; off the objects Blender's render shows the scene's
    # world (the demo's world is the command line's ambient colour, not its darker background)
    surface = np.load(os.path.join(out, "render_image_pixels.npy"))[..., 3] > 0
    assert 0.3 < surface.mean() < 1.0
    diff = np.abs(ours - cli)[..., :3][surface]
    assert diff.mean() < 0.05 and np.mean(diff.max(axis=-1) > 2) < 0.001
    lit = png16(os.path.join(out, "render_image_none.png"))
    darker = (lit - ours)[..., :3].sum(axis=-1)
    assert np.mean(darker > 30) > 0.03  # shadows: a visible share of pixels is clearly darker
    assert np.mean(darker < -6) < 0.002  # and nothing gets brighter
    # a list typed into an automatic setting reaches the technique as a list (shadow-map's light_sizes)
    assert rec["auto_list"] == [1024, 512, 1024] and rec["auto_list_render"] is None
    assert "light_sizes" in rec["auto_bad_render"]
    pixels = np.load(os.path.join(out, "render_image_pixels.npy"))  # the Image datablock, linear
    from shadow_addon.render.renderer import to_srgb8

    assert np.abs(to_srgb8(pixels).astype(np.int16) - ours).max() <= 1


def test_compare_with_reference_figures(session):
    rec, _ = session
    no_error(rec, "compare")
    assert rec["compare"]["result"] == ["FINISHED"]
    fig = rec["compare_figures"]
    assert fig["technique"] == "shadow-map" and len(fig["lights"]) == 3
    for m in fig["lights"]:
        assert m["pixels"] > 1000 and m["mismatch"] < 0.02 and m["interior_mismatch"] < 0.002
    assert rec["heat_size"] == [W, H]


def test_overlay_matches_the_command_line_and_caches(session):
    rec, out = session
    no_error(rec, "overlay")
    first, idle = rec["overlay_first"], rec["overlay_idle"]
    assert first["ok"] and idle["ok"]
    img = np.load(os.path.join(out, "overlay_first.npy"))
    cli = png16(os.path.join(out, "default_shadow-map.png"))
    ours = np.round(img * 255.0).astype(np.int16) if img.dtype.kind == "f" else img.astype(np.int16)
    surface = np.load(os.path.join(out, "render_image_pixels.npy"))[..., 3] > 0  # the same camera view
    diff = np.abs(ours[..., :3] - cli[..., :3])[surface]  # off the objects the overlay shows the world
    assert diff.mean() < 0.05 and np.mean(diff.max(axis=-1) > 2) < 0.001  # measured: max 1 level, 0.01 %
    # an idle redraw rebuilds nothing and reads no mesh
    assert idle["stats"] == first["stats"] and idle["reads"] == first["reads"]
    assert np.array_equal(np.load(os.path.join(out, "overlay_idle.npy")), img)
    # an edit re-reads that one mesh, rebuilds its batch, and changes the image
    edit, edit_idle, move = rec["overlay_edit"], rec["overlay_edit_idle"], rec["overlay_move"]
    assert edit["reads"] == first["reads"] + 1
    assert edit["stats"].get("gbuffer_batch_built", 0) == first["stats"].get("gbuffer_batch_built", 0) + 1
    assert not np.array_equal(np.load(os.path.join(out, "overlay_edit.npy")), img)
    assert edit_idle["stats"] == edit["stats"] and edit_idle["reads"] == edit["reads"]
    assert move["reads"] == edit["reads"]
    light = rec["overlay_light"]
    assert light["reads"] == move["reads"]
    assert {k: v for k, v in light["stats"].items() if "gbuffer" in k} == {
        k: v for k, v in move["stats"].items() if "gbuffer" in k
    }
    assert not np.array_equal(
        np.load(os.path.join(out, "overlay_light.npy")), np.load(os.path.join(out, "overlay_move.npy"))
    )
    assert not np.array_equal(
        np.load(os.path.join(out, "overlay_move.npy")), np.load(os.path.join(out, "overlay_edit.npy"))
    )


def test_overlay_several_views_share_batches(session):
    rec, _ = session
    first, idle = rec["overlay_first"], rec["overlay_idle"]
    second, again = rec["overlay_second_view"], rec["overlay_first_again"]
    assert second["ok"] and again["ok"] and rec["overlay_renderers"] == 2
    built = {k: v for k, v in second["stats"].items() if k != "targets_built"}
    assert built == {k: v for k, v in idle["stats"].items() if k != "targets_built"}  # no batch rebuilt
    assert second["stats"]["targets_built"] == idle["stats"]["targets_built"] + 1  # its own size
    assert again["stats"] == second["stats"] and second["reads"] == first["reads"]


def test_panels_draw_and_cache_the_mesh_report(session):
    rec, _ = session
    no_error(rec, "panels")
    assert rec["panel_reports_idle"] == 1 and rec["panel_reports_after_edit"] == 2
    assert rec["panel_large_computed"] == 0 and rec["panel_large_button"]
    assert "Open edges: 0" in rec["panel_labels"] and "Closed (2-manifold)" in rec["panel_labels"]
    assert {"technique", "overlay", "shadow_toolkit_use", "shadow_toolkit_checker"} <= set(rec["panel_props"])
    assert {"overlay_mode", "overlay_opacity", "navigate_scale"} <= set(rec["panel_overlay_props"])
    lines = [t for t in rec["panel_overlay_labels"] if t and (t.startswith("Shadows over") or t.startswith("Replace"))]
    assert len(lines) == 2 and all(len(t) < 100 for t in lines)  # one line per mode


def test_file_load_rearms_the_overlay(session):
    rec, _ = session
    no_error(rec, "file_load")
    assert rec["load_armed"] and rec["load_sync_cleared"] and rec["load_draw_ok"]


def test_overlay_survives_deletes_huge_meshes_and_undo(session):
    rec, _ = session
    no_error(rec, "overlay")
    assert rec["overlay_deleted"]["ok"]
    assert not rec["overlay_huge"]["ok"] and "GPU memory" in rec["overlay_huge"]["error"]
    assert "GPU memory" in rec["huge_render"] and "SHADOW_TOOLKIT_GPU_MEMORY_MB" in rec["huge_render"]
    assert rec["overlay_after_undo"]["ok"]


def test_render_engine_renders_an_animation(session):
    rec, out = session
    no_error(rec, "engine")
    assert rec["anim_files"] == ["anim_0001.png", "anim_0002.png"]
    a, b = (png16(os.path.join(out, f)) for f in rec["anim_files"])
    assert a.shape == (H, W, 4)
    assert np.abs(a - b).max() > 50  # the dodecahedron moved between the frames
    ref = png16(os.path.join(out, "engine_reference.png"))  # Render Image of frame 1
    assert np.abs(a - ref)[..., :3].max() <= 2
    ref = png16(os.path.join(out, "engine_reference.png"))  # Render Image of frame 1
    assert np.abs(a - ref)[..., :3].max() <= 2


def test_enable_disable_cycles_leave_nothing_behind(session):
    rec, _ = session
    no_error(rec, "cycles")
    assert rec["cycle_leftovers"] == []
    assert rec["cycle_module_seen"] and rec["cycle_rearmed"]
    assert rec["cycle_module_seen"] and rec["cycle_rearmed"]
    assert rec["uninstalled"]


def _vp(out, tag):
    return np.load(os.path.join(out, f"vp_{tag}.npy"))


def _expected_factor(out):
    """The shadow and AO factor from two frames rendered apart from the overlay: lum(shaded) / lum(lit only)."""
    shaded, lit = _vp(out, "ref_shaded"), _vp(out, "ref_lit")
    luma = np.array([0.2126, 0.7152, 0.0722], np.float32)
    on = shaded[..., 3] > 0
    den = lit[..., :3] @ luma
    f = np.ones(on.shape, np.float32)
    ok = on & (den > 1e-6)
    f[ok] = np.clip((shaded[..., :3] @ luma)[ok] / den[ok], 0.0, 1.0)
    return f, on


def _blender_image():
    """A stand-in for what Blender's engine drew (display-linear colour): smooth and far from 0."""
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    return np.stack([0.3 + 0.6 * xx / W, 0.9 - 0.5 * yy / H, 0.5 + 0.3 * np.sin(xx / 9.0)], axis=-1)


def _display(overlay, image):
    """Blender's viewport display shader: colour * (1 - overlay alpha) + overlay (premultiplied)."""
    return image * (1.0 - overlay[..., 3:]) + overlay[..., :3]


def test_shadows_mode_multiplies_blenders_view_by_the_factor(session):
    rec, out = session
    no_error(rec, "viewport")
    assert rec["mode_items"] == ["SHADOWS", "REPLACE"] and rec["default_mode"] == "SHADOWS"
    first = rec["vp_shadows"]
    assert first["ok"] and first["stats"] == {"renders": 1} and first["passes"] > 0
    f, on = _expected_factor(out)
    assert np.mean(f[on] < 0.8) > 0.05  # the demo's three spot lights cast visible shadows
    ov_in, ov_out = _vp(out, "overlay_in"), _vp(out, "shadows")
    q = np.round(ov_in * 255.0) / 255.0  # the RGBA8 buffer's own values
    # Blender's overlays keep their colour; its drawing elsewhere shows through as before
    np.testing.assert_allclose(ov_out[..., :3], q[..., :3], atol=1e-6)
    img = _blender_image()
    shown, before = _display(ov_out, img), _display(q, img)
    expected = img * (f * (1.0 - q[..., 3]))[..., None] + q[..., :3]
    assert np.abs(shown - expected).max() < 2.5 / 255.0
    # off the toolkit's surfaces and under the opaque outline band: Blender's picture, bit for bit
    assert np.abs(shown[~on] - before[~on]).max() < 1e-6 and np.abs(shown[50:53] - before[50:53]).max() < 1e-6
    assert np.abs(ov_out[~on] - q[~on]).max() < 1e-6
    # opacity 0.5: half the darkening
    half = _vp(out, "half")
    assert np.abs((1.0 - half[..., 3]) - (1.0 - 0.5 * (1.0 - f))).max() < 1.5 / 255.0
    assert rec["vp_half"]["passes"] == 0 and rec["vp_half"]["stats"] == {"blits": 1}


def test_idle_redraws_are_a_blit(session):
    rec, out = session
    no_error(rec, "viewport")
    for tag in ("shadows_idle", "half", "replace", "refined_idle", "engine_idle"):
        got = rec[f"vp_{tag}"]
        assert got["ok"] and got["passes"] == 0 and got["stats"] == {"blits": 1}, (tag, got)
    assert np.array_equal(_vp(out, "shadows_idle"), _vp(out, "shadows"))
    assert np.array_equal(_vp(out, "refined_idle"), _vp(out, "refined"))
    assert np.array_equal(_vp(out, "engine_idle"), _vp(out, "engine"))
    # Replace from the cached frame: the toolkit's picture (sRGB) of the same render
    from shadow_addon.render.renderer import to_srgb8

    ref = to_srgb8(_vp(out, "ref_shaded")).astype(np.int16)
    rep = np.round(_vp(out, "replace") * 255.0).astype(np.int16)
    assert np.abs(rep[..., :3] - ref[..., :3]).max() <= 1
    # what is rendered changed: a new frame
    assert rec["vp_object_moved"]["stats"] == {"renders": 1} and rec["vp_object_moved"]["passes"] > 0
    assert not np.array_equal(_vp(out, "object_moved"), _vp(out, "refined"))
    assert rec["vp_object_back"]["stats"] == {"renders": 1}
    assert rec["vp_selected"]["stats"] == {"blits": 1} and rec["vp_selected"]["passes"] == 0
    assert rec["vp_hidden"]["stats"] == {"renders": 1}
    hidden, shown = _vp(out, "hidden")[..., 3], _vp(out, "object_back")[..., 3]
    assert np.mean(hidden < shown - 0.05) > 0.005  # the dodecahedron's shadow is gone
    kernel = rec["vp_kernel"]
    assert kernel["stats"] == {"renders": 1} and kernel["passes"] > 0
    assert rec["vp_kernel_counters"].get("depth_reused") == 1 and rec["vp_kernel_counters"].get("depth_passes", 0) == 0


def test_navigation_renders_reduced_then_refines(session):
    rec, out = session
    no_error(rec, "viewport")
    moved = rec["vp_moved"]
    assert moved["ok"] and moved["stats"] == {"navigate_renders": 1} and moved["passes"] > 0
    assert rec["vp_moved_size"] == [W // 2, H // 2] and rec["vp_moved_refine"]
    refined = rec["vp_refined"]
    assert refined["stats"] == {"refines": 1} and not rec["vp_refined_refine"]
    # the refined frame is the full-size frame of that view (as another region rendering it afresh)
    assert rec["vp_fresh"]["stats"] == {"renders": 1}
    assert np.array_equal(_vp(out, "refined"), _vp(out, "fresh"))
    assert not np.array_equal(_vp(out, "moved"), _vp(out, "refined"))
    assert not np.array_equal(_vp(out, "refined"), _vp(out, "shadows"))


def test_rendered_shading_draws_the_linear_frame_through_draw_view(session):
    rec, out = session
    no_error(rec, "viewport")
    assert rec["vp_engine"]["ok"] and rec["vp_engine"]["stats"] == {"renders": 1}
    img, ref = _vp(out, "engine"), _vp(out, "ref_shaded")
    on = ref[..., 3] > 0
    np.testing.assert_allclose(img[on][:, :3], ref[on][:, :3], rtol=2e-3, atol=1e-3)  # scene-linear, fp16
    assert np.all(img[..., 3] == 1.0)
    np.testing.assert_allclose(img[~on][:, :3], np.broadcast_to(rec["vp_background"], img[~on][:, :3].shape), atol=1e-3)
    # the engine's methods are thin: view_draw -> overlay.view_draw -> draw_view(mode="ENGINE")
    assert {"overlay", "view_draw"} <= set(rec["engine_view_draw_names"])
    assert {"overlay", "note_updates"} <= set(rec["engine_view_update_names"])
    assert "draw_view" in rec["overlay_view_draw_names"]


def test_refine_timer_waits_for_the_view_to_stop(session):
    rec, _ = session
    no_error(rec, "viewport")
    assert rec["refine_registered"] and 0.0 < rec["refine_wait"] <= 0.3
    assert rec["refine_done"] is None and rec["refine_unregistered"]


if __name__ == "__main__" and len(sys.argv) == 5 and sys.argv[1] == "--child":
    _child(*sys.argv[2:5])
