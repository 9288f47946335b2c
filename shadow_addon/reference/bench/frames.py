"""Frame times: every technique against the bare render over scenes, lights and sizes; issue 15's target frames;
mesh preparation; GPU memory; and what is worked out from them (the targets met, the cost per light and per
million triangles)."""

from __future__ import annotations

import time

import numpy as np

from ...core.scene import scene_from_mesh
from ...core.synthetic import sphere_for
from ...render import registry as technique_registry
from .plan import (
    HORIZON,
    PEER_LIGHTS,
    TARGET_SCENE,
    TARGET_SIZE,
    Plan,
    interleaved_timings,
    mesh_for,
    target_configs,
    target_scene,
    technique_sets,
    timed_configs,
)


def measure_frames(renderer, plan: Plan, log) -> list[dict]:
    rows = []
    for scene_name in plan.scenes:
        mesh, axes = mesh_for(scene_name)
        for n_lights in plan.lights:
            scene = scene_from_mesh(mesh, axes, n_lights=n_lights)
            for w, h in plan.sizes:
                view = scene.camera.view(w, h)
                sets = technique_sets()  # the bare render first: _timed_rows takes ratios to it
                timed = interleaved_timings(renderer, scene, view, timed_configs(sets), plan.frames, plan.warmup)
                labels = [technique_registry.technique_label(n) for n in sets]
                rows += _timed_rows(scene_name, len(mesh.triangles), n_lights, "spot", (w, h), labels, timed, log)
    return rows


def _timed_rows(scene_name, triangles, n_lights, rig, size, labels, timed, log) -> list[dict]:
    """One frame-table row per configuration of ``interleaved_timings``; ``timed[0]`` is the bare render."""
    base = timed[0]["total"]
    rows = []
    for label, t in zip(labels, timed):
        rows.append(
            {
                "scene": scene_name,
                "triangles": int(triangles),
                "lights": n_lights,
                "rig": rig,
                "width": size[0],
                "height": size[1],
                "technique": label,
                "frame_ms": t["total"],
                "ratio_to_none": t["total"] / base if base else None,
                "passes_ms": {k: v for k, v in t.items() if k != "total"},
            }
        )
        ratio = rows[-1]["ratio_to_none"]
        where = f"{scene_name:15s} L={n_lights} {rig:5s} {size[0]}x{size[1]}"
        log(f"  {where} {label:20s} {t['total']:8.1f} ms  x{ratio:.2f}")
    return rows


def volume_quads(renderer, scene, view) -> dict:
    """What shadow volumes drew per light (quads, caps, counting mode), from the technique's ``info``.

    That the quads are the silhouette edges, counted independently with numpy, is asserted by
    ``tests/test_shadow_volume.py``; the bench reports the counts beside the frame times."""
    frame = renderer.render(scene, view, "shadow-volume", read_color=False)
    info = frame.info.get("shadow-volume", {})
    keep = ("volume_quads_per_light", "caps_per_light", "counting_per_light", "method")
    return {k: info[k] for k in keep if k in info}


def measure_target_frames(renderer, plan: Plan, log) -> list[dict]:
    """The frames issue 15's targets name: the bunny at 1280x720 with the spot rig (1, 4, 8 lights) and 4
    point lights, every technique and combination and SSAO's horizon mode; sphere-1M with 8 lights."""
    configs, labels = target_configs()
    mesh, axes = mesh_for(TARGET_SCENE)
    rows = []
    for rig, n in [("spot", n) for n in plan.target_lights] + [("point", PEER_LIGHTS)]:
        scene = target_scene(mesh, axes, n, rig)
        view = scene.camera.view(*TARGET_SIZE)
        timed = interleaved_timings(renderer, scene, view, configs, plan.target_frames, plan.target_warmup)
        new = _timed_rows(TARGET_SCENE, len(mesh.triangles), n, rig, TARGET_SIZE, labels, timed, log)
        quads = volume_quads(renderer, scene, view)
        for row in new:
            if row["technique"] == "shadow-volume":
                row.update(quads)
        rows += new
    mesh, axes = mesh_for("sphere-1M")
    scene = target_scene(mesh, axes, 8, "spot")
    view = scene.camera.view(*TARGET_SIZE)
    configs = timed_configs([(), ("shadow-volume",)])
    timed = interleaved_timings(renderer, scene, view, configs, plan.target_frames, plan.target_warmup)
    new = _timed_rows("sphere-1M", len(mesh.triangles), 8, "spot", TARGET_SIZE, ["none", "shadow-volume"], timed, log)
    new[1].update(volume_quads(renderer, scene, view))
    return rows + new


def measure_prep(renderer, plan: Plan, log) -> list[dict]:
    """Welding, adjacency and GPU upload time for synthetic meshes of growing size."""
    from ...core.mesh import TriMesh, weld
    from ...core.resources import Resources
    from ...passes import gbuffer

    rows = []
    sh = gbuffer.shader()
    for target in plan.prep_sizes:
        mesh = sphere_for(target)
        split = mesh.positions[mesh.triangles].reshape(-1, 3)  # unwelded: every corner its own vertex
        t0 = time.perf_counter()
        pos, tri = weld(split, np.arange(len(split)).reshape(-1, 3))
        t1 = time.perf_counter()
        fresh = TriMesh(pos, tri)
        _ = fresh.edges
        t2 = time.perf_counter()
        res = Resources()
        res.gbuffer_batches(sh, fresh)
        t3 = time.perf_counter()
        res.free()
        row = {
            "triangles": int(len(tri)),
            "weld_ms": (t1 - t0) * 1000,
            "edges_ms": (t2 - t1) * 1000,
            "upload_ms": (t3 - t2) * 1000,
        }
        rows.append(row)
        log(
            f"  prep {row['triangles']:9d} tris  weld {row['weld_ms']:7.1f}  edges {row['edges_ms']:7.1f}  "
            f"upload {row['upload_ms']:7.1f} ms"
        )
    return rows


def measure_memory(renderer, log) -> list[dict]:
    """GPU bytes of the frame targets and of each technique's textures, for 1 and 4 lights."""
    mesh, axes = mesh_for("dodecahedron")
    rows = []
    for n_lights in (1, 4):
        scene = scene_from_mesh(mesh, axes, n_lights=n_lights)
        view = scene.camera.view(1280, 720)
        for names in technique_sets():
            frame = renderer.render(scene, view, names, read_color=False)
            tech_bytes = sum(int(i.get("gpu_bytes", 0)) for i in frame.info.values())
            rows.append(
                {
                    "technique": frame.technique,
                    "lights": n_lights,
                    "width": 1280,
                    "height": 720,
                    "frame_targets_bytes": renderer.target_bytes(),
                    "technique_bytes": tech_bytes,
                    "technique_bytes_per_light": tech_bytes / n_lights,
                }
            )
    return rows


def target_checks(frames: list[dict], peers: dict | None) -> list[dict]:
    """Issue 15's targets, each ``{"target", "measured", "limit", "met"}`` (a ratio: lower or higher is better)."""
    checks = []

    def add(target, measured, limit, higher=False):
        met = measured is not None and (measured >= limit if higher else measured <= limit)
        checks.append({"target": target, "measured": measured, "limit": limit, "higher_is_better": higher, "met": met})

    def ratio(scene, lights, rig, technique):
        for r in frames:
            if (r["scene"], r["lights"], r.get("rig", "spot"), r["technique"]) == (scene, lights, rig, technique):
                return r["ratio_to_none"]
        return None

    b = TARGET_SCENE
    for rig, lights in (("spot", 1), ("spot", 4), ("point", 4)):
        add(f"ssao (hemisphere 64) x bare, {lights} {rig}", ratio(b, lights, rig, "ssao"), 2.5)
        add(f"ssao (horizon) x bare, {lights} {rig}", ratio(b, lights, rig, HORIZON), 2.0)
    for rig, lights in (("spot", 1), ("spot", 4), ("spot", 8), ("point", 4)):
        add(f"shadow-map x bare, {lights} {rig}", ratio(b, lights, rig, "shadow-map"), 1.0 + 0.5 * lights)
    add("shadow-volume x bare, sphere-1M, 8 spot", ratio("sphere-1M", 8, "spot", "shadow-volume"), 10.0)
    for rig in ("spot", "point"):
        add(f"shadow-volume x bare, 4 {rig}", ratio(b, 4, rig, "shadow-volume"), 4.0)
    if peers:
        for e in peers["engines"]:
            limit = 3.0 if e["engine"] == "workbench" else 10.0
            for label, x in e["ratio_to_ours"].items():
                if label != "none":
                    add(f"{e['engine']} / {label}, {peers['lights']} point", x, limit, higher=True)
    return checks


def scaling(frames: list[dict]) -> list[dict]:
    """Per technique and size: the cost over the bare render, per light (slope over light counts, per scene)
    and per million triangles (slope over scenes, per light count)."""
    out = []
    extra = {}
    for r in frames:
        base = next(
            (
                b["frame_ms"]
                for b in frames
                if b["technique"] == "none"
                and (b["scene"], b["lights"], b["width"]) == (r["scene"], r["lights"], r["width"])
            ),
            None,
        )
        if r["technique"] != "none" and base is not None:
            extra.setdefault((r["technique"], r["width"], r["height"]), []).append(
                (r["scene"], r["triangles"], r["lights"], r["frame_ms"] - base)
            )
    for (technique, w, h), pts in extra.items():
        per_light = {}
        for scene in sorted({p[0] for p in pts}):
            xs = [(p[2], p[3]) for p in pts if p[0] == scene]
            if len({x for x, _ in xs}) > 1:
                per_light[scene] = float(np.polyfit(*zip(*xs), 1)[0])
        per_mtri = {}
        for lights in sorted({p[2] for p in pts}):
            xs = [(p[1] / 1e6, p[3]) for p in pts if p[2] == lights]
            if len({x for x, _ in xs}) > 1:
                per_mtri[lights] = float(np.polyfit(*zip(*xs), 1)[0])
        out.append(
            {"technique": technique, "width": w, "height": h, "ms_per_light": per_light, "ms_per_mtriangles": per_mtri}
        )
    return out
