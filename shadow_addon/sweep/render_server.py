"""The render process of one sweep worker: one GPU context, one Renderer, its caches, many items.

Blender takes the thread that imports ``bpy`` for its main thread, and GPU calls work only there
(a ``Renderer`` made on another thread finds "No active GPU context").  A Dask worker runs its
tasks on executor threads, so each worker owns one of these processes instead
(:class:`shadow_addon.sweep.worker.RenderProcess`): it imports ``bpy`` on its main thread, makes
the context, and serves items over a socket until the socket closes.  Meshes, oracles and exact
references are cached between items (a mesh is loaded once per worker), the renderer keeps its
GPU caches; a crash here is one item's error, not the worker's end.

    python -c "from shadow_addon.sweep.render_server import main; main(FD)"
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from collections import OrderedDict

import numpy as np

CACHE_ITEMS = 8
"""How many meshes / oracles / references a render process keeps (least recently used go)."""


class _LRU(OrderedDict):
    def __init__(self, size: int):
        super().__init__()
        self.size = size

    def get_or(self, key, make):
        if key in self:
            self.move_to_end(key)
            return self[key]
        value = make()
        self[key] = value
        while len(self) > self.size:
            self.popitem(last=False)
        return value


class State:
    """What one render process keeps between items."""

    def __init__(self):
        from ..core.gpu_context import GPUContextError
        from ..render.renderer import Renderer

        self.renderer = None
        self.gpu_error = None
        try:
            self.renderer = Renderer()
        except GPUContextError as exc:  # every item of this worker becomes an error row saying so
            self.gpu_error = str(exc)
        self.meshes = _LRU(CACHE_ITEMS)
        self.oracles = _LRU(2)
        self.references = _LRU(CACHE_ITEMS * 2)
        self.stats = {"items": 0, "mesh_loads": 0}

    def free(self) -> None:
        if self.renderer is not None:
            self.renderer.free()
            self.renderer = None

    def mesh(self, path: str, keep_axes: bool):
        from ..core.mesh import load_obj

        st = os.stat(path) if os.path.exists(path) else None
        key = (os.path.realpath(path), keep_axes, st and (st.st_size, st.st_mtime_ns))

        def load():
            self.stats["mesh_loads"] += 1
            mesh, axes = load_obj(path, keep_axes=keep_axes)
            mesh.source["keep_axes"] = bool(keep_axes)
            return mesh, axes

        return self.meshes.get_or(key, load)


def build_scene(mesh, axes, rig: str, camera: str):
    """The render.py scene of a mesh with a rig (``default``, ``default:N`` or light specs) and a camera."""
    from ..core.placement import parse_camera, parse_light
    from ..core.scene import scene_from_mesh

    rig = rig.strip()
    if rig == "default" or rig.startswith("default:"):
        n = rig.partition(":")[2]
        try:
            n_lights = int(n) if n else 3
        except ValueError:
            raise ValueError(f"light rig {rig!r}: default:N needs a number of lights") from None
        scene = scene_from_mesh(mesh, axes, n_lights=n_lights)
    else:
        scene = scene_from_mesh(mesh, axes, n_lights=0)
        scene.lights = [parse_light(s, scene.center, scene.radius) for s in rig.split()]
    if camera.strip() not in ("", "default"):
        scene.camera = parse_camera(camera, scene.center, scene.radius)
    return scene


def _fidelity(state: State, item: dict, scene, view, frame, scene_key) -> dict:
    """Mismatch and interior mismatch over every light (pixel-weighted), AO MAE and correlation."""
    from ..core.scene import light_mask
    from ..reference import metrics
    from ..reference.oracle import Oracle

    pos, nor = frame.passes["position"], frame.passes["normal"]
    oracle = state.oracles.get_or(scene_key, lambda: Oracle(scene))
    out: dict = {}
    start = time.perf_counter()
    vis = frame.passes.get("visibility")
    if vis is not None and scene.lights:
        exact = state.references.get_or(
            (scene_key, "shadow"), lambda: [oracle.shadow_visibility(pos, nor, light) for light in scene.lights]
        )
        n = ni = 0
        wrong = wrong_i = 0.0
        for i, light in enumerate(scene.lights):
            m = metrics.shadow_metrics(vis[i], exact[i], light_mask(light, pos, nor))
            n += m["pixels"]
            ni += m["interior_pixels"]
            wrong += m["mismatch"] * m["pixels"]
            wrong_i += m["interior_mismatch"] * m["interior_pixels"]
        out.update(
            shadow_pixels=n,
            mismatch=wrong / n if n else 0.0,
            interior_mismatch=wrong_i / ni if ni else 0.0,
        )
    ao = frame.passes.get("ao")
    if ao is not None:
        ao_settings = next((s for s in frame.settings.values() if "radius" in s and "samples" in s), None)
        radius = float(ao_settings["radius"]) if ao_settings else 0.5 * scene.radius
        h, w = pos.shape[:2]
        if ao.shape != (h, w):  # e.g. half-resolution AO: compare each pixel with its AO texel
            rows = np.minimum((np.arange(h) * ao.shape[0]) // h, ao.shape[0] - 1)
            cols = np.minimum((np.arange(w) * ao.shape[1]) // w, ao.shape[1] - 1)
            ao = ao[rows[:, None], cols[None, :]]

        def reference():
            px = np.argwhere(np.all(np.isfinite(pos), axis=-1))
            if len(px) > item["ao_pixels"]:
                px = px[np.random.default_rng(0).permutation(len(px))[: item["ao_pixels"]]]
            return oracle.ambient_occlusion(pos, nor, radius, rays=item["ao_rays"], pixels=px)

        ref = state.references.get_or((scene_key, "ao", radius), reference)
        m = metrics.continuous_metrics(ao, ref)
        out.update(ao_pixels=m["pixels"], ao_mae=m["mae"], ao_correlation=m["correlation"])
    out["fidelity_s"] = time.perf_counter() - start
    return out


def render_item(state: State, item: dict) -> dict:
    """Render one item, write its outputs (atomically) and return its row (``error`` set on failure)."""
    from ..core.mesh import MeshError

    start = time.perf_counter()
    row: dict = {"error": None}
    try:
        if item.get("plan_error"):
            raise ValueError(item["plan_error"])
        if state.gpu_error:
            raise RuntimeError(state.gpu_error)
        row.update(_render(state, item))
    except MeshError as exc:
        row["error"], row["error_kind"] = str(exc), "input"
    except Exception as exc:  # noqa: BLE001 - any failure is this item's error row, never the sweep's end
        text = " ".join(str(exc).split())
        row["error"] = f"{type(exc).__name__}: {text}" if not isinstance(exc, ValueError) else text
        # a refused setting or rig is the input's; no GPU on this worker is the machine's; the rest is ours
        row["error_kind"] = (
            "input" if isinstance(exc, ValueError) else "infrastructure" if state.gpu_error else "internal"
        )
    row["wall_s"] = time.perf_counter() - start
    row["render_pid"] = os.getpid()
    state.stats["items"] += 1
    return row


def _render(state: State, item: dict) -> dict:
    from ..output import files, sidecar
    from ..render import registry

    renderer = state.renderer
    loads = state.stats["mesh_loads"]
    mesh, axes = state.mesh(item["mesh"], item.get("keep_axes", False))
    mesh_loaded = state.stats["mesh_loads"] > loads
    scene = build_scene(mesh, axes, item["rig"], item["camera"])
    w, h = item["width"], item["height"]
    view = scene.camera.view(w, h)
    names = tuple(item["names"])
    settings = item["settings"]
    for _ in range(item["warmup"]):
        renderer.render(scene, view, names, settings, read_color=False)
    totals = []
    for _ in range(item["frames"] - 1):
        totals.append(renderer.render(scene, view, names, settings, read_color=False).timings["total"])
    want_passes = bool(item["fidelity"] or item["passes"])
    frame = renderer.render(scene, view, names, settings, passes=want_passes)
    totals.append(frame.timings["total"])

    folder = item["dir"]
    label = registry.technique_label(names)
    stem = mesh.name
    base = os.path.join(folder, f"{stem}_{label}")
    image = base + ".png"
    npz = base + ".npz" if item["passes"] else None
    files.write_png(image, frame.srgb8())
    if npz:
        files.write_npz(npz, frame.passes)
    data = sidecar.build(
        scene, view, frame, stem, os.path.basename(image), npz and os.path.basename(npz), renderer.renderer_string
    )
    data["sweep_item"] = item["item"]
    files.write_json(base + ".json", data)

    row = {
        "triangles": int(len(mesh.triangles)),
        "lights": len(scene.lights),
        "mesh_loaded": mesh_loaded,  # False: the mesh came from this render process's cache
        "frame_ms": statistics.median(totals),
        "timings": {k: round(v, 3) for k, v in frame.timings.items()},
        "image": os.path.relpath(image, os.path.dirname(os.path.dirname(folder))),
        "warnings": frame.warnings,
    }
    if item["fidelity"]:
        scene_key = (mesh.key, item["rig"], item["camera"], w, h)
        row.update(_fidelity(state, item, scene, view, frame, scene_key))
    return row


def main(fd: int) -> None:
    """Serve items on the socket ``fd`` until it closes: receive an item dict, send back its row."""
    from multiprocessing.connection import Connection

    conn = Connection(fd)
    state = State()
    conn.send({"ready": True, "pid": os.getpid(), "gpu_error": state.gpu_error})
    try:
        while True:
            try:
                item = conn.recv()
            except (EOFError, OSError):
                break
            if item is None:
                break
            conn.send(render_item(state, item))
    finally:
        state.free()  # GPU objects must go before the interpreter ends (else a SIGSEGV at exit)
        conn.close()
    sys.stdout.flush()
