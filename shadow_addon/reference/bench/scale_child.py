"""The scale section's child process (:mod:`.scale`): a fresh Blender with the add-on installed from its zip into a
private user folder, the scenes of its spec built with ``bpy`` and timed with F12, the numbers written as JSON after
each scene (what a later failure interrupts survives).

    python -m shadow_addon.reference.bench.scale_child SPEC.json OUT.json

(the parent, :func:`.scale.measure_scale`, starts it).
"""

from __future__ import annotations

import json
import statistics
import sys
import time

from .scale import PEERS

PACKAGE = "bl_ext.user_default.shadow_toolkit"


def _say(text: str) -> None:
    print(f"scale: {text}", flush=True)


def _clear(bpy) -> None:
    """An empty file: no objects, meshes, materials, lights, cameras or node groups left from an earlier scene."""
    for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.materials, bpy.data.lights, bpy.data.cameras):
        for item in list(coll):
            coll.remove(item)
    for ng in list(bpy.data.node_groups):
        bpy.data.node_groups.remove(ng)


def _triangles(me) -> int:
    import numpy as np

    counts = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("loop_total", counts)
    return int((counts - 2).sum())


def _palette(bpy, n: int = 8) -> list:
    import colorsys

    mats = []
    for i in range(n):
        mat = bpy.data.materials.new(f"scale_colour_{i}")
        mat.diffuse_color = (*colorsys.hsv_to_rgb(i / n, 0.6, 0.85), 1.0)
        mats.append(mat)
    return mats


def _shapes(bpy) -> list:
    """The small meshes objects are copied from: varied shapes of 12 to 80 triangles."""
    ops = bpy.ops.mesh
    makers = [
        lambda: ops.primitive_ico_sphere_add(subdivisions=1, radius=0.3),
        lambda: ops.primitive_cube_add(size=0.5),
        lambda: ops.primitive_cone_add(vertices=12, radius1=0.3, depth=0.6),
        lambda: ops.primitive_cylinder_add(vertices=12, radius=0.25, depth=0.5),
        lambda: ops.primitive_torus_add(major_segments=12, minor_segments=4, major_radius=0.3, minor_radius=0.1),
        lambda: ops.primitive_uv_sphere_add(segments=8, ring_count=5, radius=0.3),
    ]
    shapes = []
    for make in makers:
        make()
        ob = bpy.context.object
        shapes.append(ob.data)
        bpy.data.objects.remove(ob)
    return shapes


def _build_objects(bpy, n: int) -> dict:
    """``n`` distinct meshes (each its own data, vertices jittered) of varied shapes and colours on the floor."""
    import numpy as np

    rng = np.random.default_rng(1)
    shapes, mats = _shapes(bpy), _palette(bpy)
    cos = []
    for me in shapes:
        co = np.empty(len(me.vertices) * 3, np.float32)
        me.vertices.foreach_get("co", co)
        cos.append(co.reshape(-1, 3))
    col = bpy.context.scene.collection
    tris = 0
    for i in range(n):
        k = i % len(shapes)
        me = shapes[k].copy()
        co = cos[k] * (rng.uniform(0.6, 1.3) * (1 + 0.15 * rng.random((len(cos[k]), 1))))
        me.vertices.foreach_set("co", co.astype(np.float32).ravel())
        me.update()
        me.materials.append(mats[i % len(mats)])
        ob = bpy.data.objects.new(f"o{i}", me)
        ob.location = (rng.uniform(-18, 18), rng.uniform(-18, 18), 0.35)
        ob.rotation_euler = (0.0, 0.0, rng.uniform(0, 6.283))
        ob.color = (*rng.uniform(0.2, 1.0, 3), 1.0)
        col.objects.link(ob)
        tris += _triangles(me)
    for me in shapes:
        bpy.data.meshes.remove(me)
    return {"objects": n, "triangles": tris}


def _build_instances(bpy, n: int) -> dict:
    """A plane whose geometry nodes put an instance of a 1,984-triangle UV sphere on each point of a grid."""
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=32, radius=0.15, location=(0, 0, -50))
    proto = bpy.context.object
    proto.hide_render = True
    proto.data.materials.append(_palette(bpy, 1)[0])
    bpy.ops.mesh.primitive_plane_add(size=36, location=(0, 0, 0.3))
    host = bpy.context.object
    from ...bridge.scene_build import scatter_instances

    side = max(2, int(round(n**0.5)))
    scatter_instances(host, proto, 36.0, side)
    per = _triangles(proto.data)
    return {"objects": side * side, "instances": side * side, "triangles": side * side * per, "mesh_triangles": per}


def _build_big(bpy, n: int) -> dict:
    """One sphere of about ``n`` triangles (``core.synthetic.sphere_for``, 3 m across, on the floor), made with
    ``foreach_set``: Blender's own UV sphere operator takes minutes above a million triangles."""
    from ...bridge.scene_build import mesh_data
    from ...core.synthetic import sphere_for

    mesh = sphere_for(n)
    pos = mesh.positions / max(float(abs(mesh.positions).max()), 1e-9) * 3.0 + (0.0, 0.0, 3.0)
    me = mesh_data("big", pos, mesh.triangles)
    me.materials.append(_palette(bpy, 1)[0])
    bpy.context.scene.collection.objects.link(bpy.data.objects.new("big", me))
    return {"objects": 1, "triangles": _triangles(me)}


def _build_field(bpy, n: int) -> dict:
    """``n`` meshes (a 7x7 grid of varied shapes, about 1.5 m, 8 m apart) on a 60 m floor."""
    import numpy as np

    rng = np.random.default_rng(2)
    ops = bpy.ops.mesh
    makers = [
        lambda loc: ops.primitive_monkey_add(size=1.5, location=loc),
        lambda loc: ops.primitive_torus_add(major_radius=0.7, minor_radius=0.25, location=loc),
        lambda loc: ops.primitive_cone_add(radius1=0.7, depth=1.5, location=loc),
        lambda loc: ops.primitive_cylinder_add(radius=0.5, depth=1.5, location=loc),
        lambda loc: ops.primitive_ico_sphere_add(subdivisions=3, radius=0.75, location=loc),
        lambda loc: ops.primitive_cube_add(size=1.2, location=loc),
        lambda loc: ops.primitive_uv_sphere_add(radius=0.75, location=loc),
    ]
    side = int(round(n**0.5))
    tris = 0
    for i in range(side * side):
        x, y = (i % side - (side - 1) / 2) * 8.0, (i // side - (side - 1) / 2) * 8.0
        makers[i % len(makers)]((x, y, 1.0))
        ob = bpy.context.object
        ob.rotation_euler = tuple(rng.uniform(0, 6.283, 3))
        ob.color = (*rng.uniform(0.3, 1.0, 3), 1.0)
        tris += _triangles(ob.data)
    bpy.ops.mesh.primitive_plane_add(size=60)
    bpy.ops.object.light_add(type="SUN", location=(0, 0, 20), rotation=(0.6, 0.2, 0.4))
    bpy.ops.object.camera_add(location=(0, -45, 30), rotation=(0.98, 0, 0))
    bpy.context.scene.camera = bpy.context.object
    return {"objects": side * side, "triangles": tris}


def _rig(bpy) -> None:
    """The 40 m floor, a sun and a spot (issue 23's rig), and the camera."""
    bpy.ops.mesh.primitive_plane_add(size=40)
    bpy.ops.object.light_add(type="SUN", location=(0, 0, 10), rotation=(0.5, 0.3, 0))
    bpy.ops.object.light_add(type="SPOT", location=(5, -5, 8), rotation=(0.6, 0, 0.8))
    bpy.context.object.data.spot_size = 1.2
    bpy.ops.object.camera_add(location=(0, -30, 18), rotation=(1.05, 0, 0))
    bpy.context.scene.camera = bpy.context.object


def _eevee_id(bpy) -> str:
    items = bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items.keys()
    return "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in items else "BLENDER_EEVEE"


def _configure(bpy, label: str, limit: int = 0) -> None:
    s = bpy.context.scene
    if label == "workbench":
        s.render.engine = "BLENDER_WORKBENCH"
        s.display.shading.show_shadows = True
    elif label == "eevee":
        s.render.engine = _eevee_id(bpy)
        s.eevee.taa_render_samples = 1
    else:
        s.render.engine = "SHADOW_TOOLKIT"
        s.shadow_toolkit.technique = label
        s.shadow_toolkit.max_triangles = limit


MOVED_PAIRS = 15
"""Unchanged / moved F12 pairs timed per technique for the one-moved ratio (at least as many as the warm F12s).  15:
with 7 the ratio of one technique moved by 0.1 between two runs of the same code on a busy machine."""


def _f12(bpy) -> float:
    t = time.perf_counter()
    bpy.ops.render.render()
    return time.perf_counter() - t


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]


def _time_config(bpy, label: str, frames: int, slow_s: float, move=None, limit: int = 0) -> tuple[dict, dict | None]:
    """One configuration: a warm-up F12, then ``frames`` warm F12s (one when the warm-up took over ``slow_s``);
    with ``move`` (a callable moving one object), :data:`MOVED_PAIRS` pairs of an unchanged F12 and an F12 after
    a move; ``limit``: the Triangle Limit (0: the
    default, automatic)."""
    _configure(bpy, label, limit)
    try:
        cold = _f12(bpy)
        n = 1 if cold > slow_s else frames
        times = [_f12(bpy) for _ in range(n)]
    except Exception as exc:  # a refused scene (the triangle limit) reports an error: record it
        _say(f"{label:20s} error: {_first_line(exc)}")
        return {"error": _first_line(exc)}, None
    row = {"times_s": times, "n": len(times), "cold_ms": cold * 1000, "median_ms": statistics.median(times) * 1000}
    moved = None
    if move is not None:  # pairs of an unchanged F12 and an F12 after a move: the ratio of their medians, so the
        mt, wt = [], []  # machine's drift over the block weighs on both alike
        for k in range(max(MOVED_PAIRS, len(times))):
            wt.append(_f12(bpy))
            move(k)
            mt.append(_f12(bpy))
        moved = {"times_s": mt, "paired_warm_s": wt, "median_ms": statistics.median(mt) * 1000}
        moved["ratio_to_warm"] = statistics.median(mt) / statistics.median(wt)
    extra = f"  moved {moved['median_ms']:8.0f} ms x{moved['ratio_to_warm']:.2f}" if moved else ""
    _say(f"{label:20s} {row['median_ms']:9.0f} ms (n {row['n']}, cold {row['cold_ms']:.0f}){extra}")
    return row, moved


def _field_fidelity(bpy, width: int, height: int) -> dict:
    """Shadow-map visibility of the sun (the toolkit's defaults, what the engine renders) against the oracle,
    on the scene read from Blender as the engine reads it."""
    from ...bridge import sync
    from ...core.scene import light_mask
    from ...render.renderer import Renderer
    from .. import metrics
    from ..oracle import Oracle

    depsgraph = bpy.context.evaluated_depsgraph_get()
    scene = sync.scene_from_blender(bpy.context.scene, depsgraph, width, height, render=True)
    view = scene.camera.view(width, height)
    with Renderer() as renderer:
        t = time.perf_counter()
        frame = renderer.render(scene, view, "shadow-map", passes=True)
        render_ms = (time.perf_counter() - t) * 1000
        base = renderer.render(scene, view, "none", passes=True)
        pos, nor = base.passes["position"], base.passes["normal"]
        exact = Oracle(scene).shadow_visibility(pos, nor, scene.lights[0])
        shadow = metrics.shadow_metrics(frame.passes["visibility"][0], exact, light_mask(scene.lights[0], pos, nor))
    return {"shadow": shadow, "render_ms": render_ms, "lights": len(scene.lights)}


def child(spec_path: str, out_path: str) -> int:
    import importlib

    import bpy

    with open(spec_path, encoding="utf-8") as fh:
        spec = json.load(fh)
    assert bpy.ops.extensions.package_install_files(
        filepath=spec["zip"], repo="user_default", enable_on_install=True
    ) == {"FINISHED"}
    importlib.import_module(PACKAGE)
    from ...core.gpu_context import ensure_gpu
    from .plan import machine

    ensure_gpu()
    w, h = spec["size"]
    out = {"machine": machine(), "scenes": []}
    for sc in spec["scenes"]:
        _clear(bpy)
        s = bpy.context.scene
        s.render.resolution_x, s.render.resolution_y, s.render.resolution_percentage = w, h, 100
        s.render.use_persistent_data = bool(spec.get("persistent_data", True))
        t0 = time.perf_counter()
        kind = sc["kind"]
        build = {"objects": _build_objects, "instances": _build_instances, "big": _build_big, "field": _build_field}
        row = dict(sc, **build[kind](bpy, sc["count"]))
        row["persistent_data"] = bool(s.render.use_persistent_data)
        if kind != "field":
            _rig(bpy)
        bpy.context.view_layer.update()
        row["build_s"] = time.perf_counter() - t0
        _say(f"{sc['name']}: {row['objects']} objects, {row['triangles']} triangles, built in {row['build_s']:.1f} s")
        if kind == "field":
            row.update(_field_fidelity(bpy, w, h))
            _say(
                f"{'shadow-map':20s} mismatch {row['shadow']['mismatch']:.4f}, interior "
                f"{row['shadow']['interior_mismatch']:.4f}"
            )
        else:
            row["configs"], row["moved"] = {}, {}
            names = [o.name for o in s.objects if o.type == "MESH" and o.name.startswith("o")]

            def move(k, names=names):
                ob = bpy.data.objects[names[(7 * k + 5) % len(names)]]
                ob.location.x += 0.5 if k % 2 == 0 else -0.5

            for label in list(spec["techniques"]) + list(PEERS):
                mover = move if sc.get("move") and label not in PEERS and names else None
                row["configs"][label], moved = _time_config(
                    bpy, label, spec["frames"], spec["slow_s"], mover, sc.get("max_triangles", 0)
                )
                if moved:
                    row["moved"][label] = moved
        out["scenes"].append(row)
        with open(out_path, "w", encoding="utf-8") as fh:  # what is done so far survives a later failure
            json.dump(out, fh)
    return 0


if __name__ == "__main__":
    sys.exit(child(sys.argv[1], sys.argv[2]))
