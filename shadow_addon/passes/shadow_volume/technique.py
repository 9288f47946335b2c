"""Shadow volumes, the technique: :class:`ShadowVolume`, its settings and its frame as named steps.

``run`` is a sequence of steps sharing one :class:`.frame.VolumeFrame`:

1. :meth:`ShadowVolume._begin`: the casters and their per-mesh data (cached in ``Resources`` by
   ``mesh.key``), the method's shaders, the volume projection, the z-pass start and clip planes;
2. per light, :meth:`ShadowVolume._shadow_light`: for each point of the light's shape
   (``samples``) plan the silhouettes in numpy (:meth:`ShadowVolume._plan`,
   :func:`.planning.plan_silhouettes`), count the volumes (:func:`.counting.count_pass`) and
   resolve the count into the light's visibility layer (:func:`.counting.resolve`); with ``debug``,
   :meth:`ShadowVolume._debug_light` reads the counts back and counts the volumes as fog;
3. :meth:`ShadowVolume._result`: the sidecar's figures (:meth:`ShadowVolume._info`) and the
   debug arrays.

Cached on the technique: the count target and the visibility array (per frame size and light
count), one uniform block per mesh, light and mode, the all-edges template batches, and (silhouette)
every caster's light-space volumes per light sample (:class:`.planning.VolumeCache`: signs,
silhouette records, volume triangles and their GPU index batches, keyed by the mesh's content, the
object's matrix, the light sample and ``casters``).  A redraw where only the camera moved plans
nothing: per caster and light it only tests the near plane against the light (z-pass without caps
or z-fail with them, each set made once) and uploads the frame's view matrices
(``counters['volumes_reused']``, ``batches_built`` unchanged).  An instanced object is one caster
(:class:`.instanced.InstancedCaster`) planned for all its instances at once (:mod:`.instanced`).
"""

from __future__ import annotations

import time

import bpy  # noqa: F401  (Blender first: gpu exists only once it is loaded)
import gpu
import numpy as np

from ...core import compat, gpu_util
from ...core.lightshape import sample_lights, soft_sample_count
from ...core.settings import Setting
from ..technique import Technique, TechniqueResult
from . import counting, instanced, planning
from .adjacency import build_adjacency
from .frame import LightFigures, VolumeFrame
from .planning import (
    CASTER_MODES,
    COUNTINGS,
    MAX_SAMPLES,
    METHODS,
    Caster,
    VolumeCache,
    debug_image,
    invertible,
    mesh_bounds,
    near_rectangle,
    receiver_box_planes,
)
from .shaders import (
    SilhouetteMesh,
    VolumeMesh,
    instanced_shader,
    resolve_shader,
    sign_shader,
    silhouette_shader,
    template_batches,
)
from .shaders import volume_shader as all_edges_shader

VOLUME_CACHE_BYTES = 256 * 1024 * 1024
"""Most host bytes of light-space volumes kept between frames (signs, records, triangles; the GPU index
buffers made from the triangles about as much again); past it a frame plans the rest anew."""


def _frame_scene(scene, silhouette: bool):
    """The scene a frame casts from: all-edges expands every instanced object (one caster per instance);
    silhouette keeps them, except one whose instances overflow the int32 codes (:func:`.instanced.fits`)."""
    import dataclasses

    from ...core.instances import expand_instances

    objs = scene.objects
    if not silhouette:
        return expand_instances(scene)
    if all(o.instances is None or instanced.fits(len(o.mesh.positions), o.count) for o in objs):
        return scene
    out = []
    for o in objs:
        keep = o.instances is None or instanced.fits(len(o.mesh.positions), o.count)
        out.extend([o] if keep else [o.instance(i) for i in range(o.count)])
    return dataclasses.replace(scene, objects=out)


class ShadowVolume(Technique):
    name = "shadow-volume"
    kind = "shadow"
    label = "Shadow Volume"
    description = "Silhouette extrusion and z-fail counting: exact hard shadows, more fill rate"
    cli_title = "shadow volumes (--technique shadow-volume)"
    SETTINGS = (
        Setting(
            "bias",
            1e-4,
            "depth offset towards the camera for the z-fail test",
            min=0.0,
            max=0.1,
            unit="bounding radii",
            flag="--sv-bias",
            trades="More bias: less self-shadowing speckle on grazing faces, shadows shrink at contacts",
        ),
        Setting(
            "casters",
            "auto",
            "which triangles cast: 'both' (exact on any mesh), 'front' (light-facing only: "
            "closed meshes), 'auto' (front where the mesh is closed and the light outside it)",
            choices=CASTER_MODES,
            flag="--sv-casters",
            trades="Front faces only halve the volume geometry, exact on closed meshes only",
        ),
        Setting(
            "samples",
            1,
            "points on each light's shape that cast a volume, averaged into soft shadows (1: exact hard shadows)",
            min=1,
            max=MAX_SAMPLES,
            flag="--sv-samples",
            trades="More samples: smoother penumbrae from the light's radius or size, one volume pass per sample",
            blender_default=16,  # Blender scenes: soft from each light's size (a light without one: 1 pass)
        ),
        Setting(
            "method",
            "silhouette",
            "how volumes are built: 'silhouette' (silhouette edges found per light on the CPU, z-pass "
            "without caps where the camera provably sees no volume start), 'all-edges' (every edge and "
            "triangle instanced on the GPU, z-fail with caps)",
            choices=METHODS,
            flag="--sv-method",
            trades="Same shadows; silhouette draws only silhouette quads (and caps where needed), all-edges "
            "has no per-light CPU work but vertex work for every edge",
        ),
        Setting(
            "counting",
            "auto",
            "silhouette method: 'auto' (z-pass without caps, clipped to the receivers' box, for each object and "
            "light whose volumes provably miss the camera's near-plane rectangle; z-fail elsewhere), 'z-fail' "
            "(always z-fail with caps, as all-edges)",
            choices=COUNTINGS,
            flag="--sv-counting",
            trades="auto draws no caps and clips the volumes where it can (same shadows up to pixels exactly on "
            "a volume edge); z-fail draws the caps everywhere, bit for bit as all-edges",
        ),
        Setting(
            "hard_below",
            0.5,
            "soft shadows: a light whose penumbra is under this many pixels wide on screen casts a hard shadow "
            "(one pass, not samples); the width is a bound from its size, the scene's box and the pixel size at "
            "the nearest point of it (0: every light with a size takes samples)",
            min=0.0,
            max=8.0,
            unit="pixels",
            flag="--sv-hard-below",
            trades="Larger: more lights drawn hard in one pass, their thin penumbrae lost",
        ),
        Setting(
            "debug",
            False,
            "also write a picture of the volumes (<stem>_shadow-volume_volumes.png) and their counts (sv_count)",
            flag="--sv-debug",
            trades="Shows the method's internals; costs a readback",
        ),
    )

    def __init__(self, renderer):
        super().__init__(renderer)
        self._size = None
        self._counts = self._count_fb = None
        self._packed = self._packed_fb = None
        self._layers_tex = self._layers_fb = None
        self._visibility = None
        self._layer_fbs: list = []
        self._ubos: dict = {}
        self._template = None
        self._volumes = VolumeCache(VOLUME_CACHE_BYTES)
        self.counters = self._volumes.counters  # volumes_planned / volumes_reused / volumes_uncached
        self.counters["batches_built"] = 0

    # -- resources ------------------------------------------------------------------------------
    def _targets(self, width: int, height: int, layers: int):
        if self._size != (width, height, layers):
            self._counts = gpu_util.new_texture((width, height), "shadow-volume counts", format="R32F")
            self._count_fb = gpu.types.GPUFrameBuffer(color_slots=(self._counts,))
            self._packed = self._packed_fb = self._layers_tex = self._layers_fb = None
            self._visibility = gpu_util.new_texture((width, height), "shadow volumes", layers=layers, format="R16F")
            self._layer_fbs = [
                gpu.types.GPUFrameBuffer(color_slots=(compat.layer_attachment(self._visibility, i),))
                for i in range(layers)
            ]
            self._size = (width, height, layers)
        return self._visibility

    def _packed_target(self):
        """Soft shadows' count target: RGBA32F, four light samples' counts at once (one per channel)."""
        if self._packed is None:
            w, h, _ = self._size
            self._packed = gpu_util.new_texture((w, h), "shadow-volume sample counts", format="RGBA32F")
            self._packed_fb = gpu.types.GPUFrameBuffer(color_slots=(self._packed,))
        return self._packed, self._packed_fb

    def _debug_target(self):
        if self._layers_tex is None:
            w, h, _ = self._size
            self._layers_tex = gpu_util.new_texture((w, h), "shadow-volume debug view", format="R32F")
            self._layers_fb = gpu.types.GPUFrameBuffer(color_slots=(self._layers_tex,))
        return self._layers_fb

    def _ubo(self, key, data: bytes):
        ubo = self._ubos.get(key)
        if ubo is None:
            ubo = gpu.types.GPUUniformBuf(data)
            self._ubos[key] = ubo
        else:
            ubo.update(data)
        return ubo

    def _template_batch(self, shader):
        """The all-edges template batches (:func:`.shaders.template_batches`), made once."""
        if self._template is None:
            self._template = template_batches(shader)
        return self._template

    def free(self) -> None:
        self._counts = self._count_fb = self._layers_tex = self._layers_fb = self._visibility = None
        self._packed = self._packed_fb = None
        self._layer_fbs = []
        self._ubos = {}
        self._template = None
        self._volumes.clear()
        self._size = None

    # -- the frame ----------------------------------------------------------------------------------
    def run(self, ctx, settings: dict) -> TechniqueResult:
        """One frame: set up (:meth:`_begin`), each light's layer (:meth:`_shadow_light`), the result.

        silhouette: an instanced object's instances are planned together and drawn instanced
        (:mod:`.instanced`); all-edges (and an object too large for the int32 codes) casts as one
        object per instance (``expand_instances``)."""
        import dataclasses

        ctx = dataclasses.replace(ctx, scene=_frame_scene(ctx.scene, settings["method"] == "silhouette"))
        f = self._begin(ctx, settings)
        start = dict(self.counters)
        with ctx.timer.section("shadow_volume", self._layer_fbs[0]):
            counting.begin()
            box = f.scene.world_bounds(include_floor=True, exact=False)  # the penumbra bounds' box: a bound will do
            for i, light in enumerate(f.lights):
                self._shadow_light(f, i, light, box)
            if not f.lights:
                with self._layer_fbs[0].bind():
                    self._layer_fbs[0].clear(color=(1.0, 1.0, 1.0, 1.0))
        # uniform blocks are keyed (object index, light index, mode): drop those of objects or lights now gone
        n_objects, n_lights = len(f.scene.objects), len(f.lights)
        self._ubos = {k: u for k, u in self._ubos.items() if k[0] < n_objects and k[1] < n_lights}
        self._volumes.end_frame()  # light-space volumes this frame did not use are dropped
        self.counters["batches_built"] += f.batches_built
        f.reuse = {k: self.counters[k] - start[k] for k in ("volumes_planned", "volumes_reused", "batches_built")}
        return self._result(f)

    @staticmethod
    def _mesh_data(resources, mesh, silhouette: bool):
        """A mesh's adjacency and the method's per-mesh data, cached in ``Resources`` by ``mesh.key``."""
        adj = resources.cache("sv_adjacency", mesh.key, lambda: build_adjacency(mesh))
        if silhouette:
            return resources.cache("sv_mesh", mesh.key, lambda: SilhouetteMesh(mesh, adj))
        return resources.cache("sv_mesh_gpu", mesh.key, lambda: VolumeMesh(mesh, adj))

    def _casters(self, resources, scene, silhouette: bool) -> tuple[list[Caster], list[str]]:
        """The mesh objects that cast, with their per-mesh data, and the names of flattened ones."""
        flat, casters = [], []
        for index, obj in enumerate(scene.objects):
            if obj.is_floor:
                continue
            if obj.instances is None:
                if invertible(obj.matrix):
                    casters.append(Caster(index, obj, self._mesh_data(resources, obj.mesh, silhouette)))
                else:
                    flat.append(obj.mesh.name)
                continue
            rows = instanced.invertible_rows(obj.instances)
            flat.extend([obj.mesh.name] * int(len(rows) - rows.sum()))
            if rows.any():
                vm = self._mesh_data(resources, obj.mesh, silhouette)
                casters.append(instanced.InstancedCaster(index, obj, vm, np.ascontiguousarray(obj.instances[rows])))
        return casters, flat

    def _clip_planes(self, resources, scene, near_quad):
        """World clip planes of the receivers' box (every object's bounds, cached per mesh)."""
        boxes, extra = [], []
        for obj in scene.objects:
            b = resources.cache("sv_bounds", obj.mesh.key, lambda m=obj.mesh: mesh_bounds(m))
            if b is None:
                continue
            if obj.instances is None:
                boxes.append((b[0], b[1], obj.matrix))
            else:
                c = np.array(
                    [[x, y, z] for x in (b[0][0], b[1][0]) for y in (b[0][1], b[1][1]) for z in (b[0][2], b[1][2])]
                )
                m = obj.instances
                extra.append((np.einsum("nij,kj->nki", m[:, :3, :3], c) + m[:, None, :3, 3]).reshape(-1, 3))
        return receiver_box_planes(boxes, near_quad, scene.radius, extra)

    def _begin(self, ctx, settings: dict) -> VolumeFrame:
        """Step 1: casters, targets, shaders, the volume projection, the z-pass start and clip planes."""
        scene, view, gbuf = ctx.scene, ctx.view, ctx.gbuffer
        resources = ctx.renderer.resources
        silhouette = settings["method"] == "silhouette"
        casters, flat = self._casters(resources, scene, silhouette)
        self._targets(gbuf.width, gbuf.height, max(len(scene.lights), 1))
        sh, can_clip = silhouette_shader() if silhouette else (all_edges_shader(), False)
        near_quad = near_rectangle(view) if silhouette and settings["counting"] == "auto" else None
        clip = self._clip_planes(resources, scene, near_quad) if near_quad is not None and can_clip else None
        return VolumeFrame(
            scene=scene,
            view=view,
            gbuf=gbuf,
            settings=settings,
            casters=casters,
            flat=flat,
            shader=sh,
            can_clip=can_clip,
            signer=None if silhouette else sign_shader(),
            resolve=resolve_shader(),
            template=None if silhouette else self._template_batch(sh),
            vp=planning.volume_projection(view.proj_matrix) @ view.view_matrix,
            depth_world=-view.view_matrix[2],
            bias=settings["bias"] * scene.radius,
            near_quad=near_quad,
            clip=clip,
            ubo=self._ubo,
            figures=LightFigures.for_lights(len(scene.lights)),
            cache=self._volumes if silhouette else None,
            instanced=instanced_shader(can_clip) if silhouette else None,
        )

    def _plan(self, f: VolumeFrame, light, reach=None) -> list[planning.CasterVolumes]:
        """silhouette: every caster's volume triangles for one light (sample), found with numpy; ``reach``: the
        real light of the sample (casters out of its reach cast nothing, :func:`.planning.out_of_reach`)."""
        start = time.perf_counter()
        plain = [c for c in f.casters if isinstance(c, Caster)]
        many = [c for c in f.casters if not isinstance(c, Caster)]
        mode = f.settings["casters"]
        volumes = planning.plan_silhouettes(plain, light, f.near_quad, f.scene.radius, mode, f.cache, reach)
        volumes += instanced.plan_instanced_casters(
            many, light, f.near_quad, f.vp, f.scene.radius, mode, f.cache, reach
        )
        for v in volumes:
            f.figures.modes.update(v.modes)
        f.figures.cpu_seconds += time.perf_counter() - start
        return volumes

    def _shadow_light(self, f: VolumeFrame, i: int, light, box) -> None:
        """Step 2: one light's visibility layer; soft shadows add one volume pass per point of its shape (one
        hard pass where its penumbra is under ``hard_below`` pixels on screen, bounded in the world ``box``)."""
        n = soft_sample_count(light, f.settings["samples"], *box, f.view, f.settings["hard_below"])
        f.figures.samples[i] = n
        points = sample_lights(light, n, f.scene.center) if n > 1 else [light]
        soft = len(points) > 1
        if soft:
            with self._layer_fbs[i].bind():
                self._layer_fbs[i].clear(color=(0.0, 0.0, 0.0, 0.0))
        volumes = None
        samples = counting.sample_block(light, points) if soft else None
        counts, fb = self._packed_target() if soft else (self._counts, self._count_fb)
        pack = counting.PACK if soft else 1
        for k, sample in enumerate(points):
            if f.silhouette:
                volumes = self._plan(f, sample, light)
                for v in volumes:
                    f.figures.quads[i] += v.quads
                    f.figures.caps[i] += v.caps
                    f.figures.counting[i].update(v.countings)
            counting.count_pass(f, fb, i, sample, False, volumes, channel=k % pack if soft else None, reach=light)
            if k % pack == pack - 1 or k == len(points) - 1:
                first = k - k % pack
                counting.resolve(f, counts, self._layer_fbs[i], 1.0 / len(points), soft, samples, first, k - first + 1)
        if f.settings["debug"]:
            self._debug_light(f, i, light, volumes, soft)

    def _debug_light(self, f: VolumeFrame, i: int, light, volumes, soft: bool) -> None:
        """debug: read back the light's (last sample's) counts and count its volumes as fog."""
        if soft:  # the last sample's channel of the packed counts
            last = f.figures.samples[i] - 1
            packed = gpu_util.read_framebuffer_layer(self._packed_target()[1], *f.size, channels=4)
            f.counts.append(np.ascontiguousarray(packed[..., last % counting.PACK]))
        else:
            f.counts.append(gpu_util.read_framebuffer_layer(self._count_fb, *f.size))
        fb = self._debug_target()
        if f.silhouette and soft:
            volumes = self._plan(f, light)
        counting.count_pass(f, fb, i, light, True, volumes, reach=light)
        f.layers.append(gpu_util.read_framebuffer_layer(fb, *f.size))

    def _info(self, f: VolumeFrame) -> dict:
        """The sidecar's figures of the frame."""
        meshes = [c.mesh for c in f.casters]
        fig = f.figures
        info = {
            "meshes": [{"name": vm.name, "closed": vm.closed, **vm.adjacency.as_dict()} for vm in meshes],
            "method": f.settings["method"],
            "caster_modes": sorted(fig.modes),
            # per light, summed over its samples and casters: quads drawn (silhouette: records with
            # m != 0; all-edges: every record instanced), cap triangles drawn, z-pass / z-fail / mixed
            "volume_quads_per_light": fig.quads,
            "caps_per_light": fig.caps,
            "counting_per_light": fig.counting_labels(),
            "draw_calls_per_light": fig.draws,
            "silhouette_ms": round(fig.cpu_seconds * 1000.0, 3),
            # silhouette: caster x light-sample volumes planned anew / taken from the last frame (a
            # camera-only redraw plans none), GPU index batches uploaded
            **f.reuse,
            "light_samples": list(fig.samples),
            "gpu_bytes": int(
                sum(vm.bytes for vm in meshes)
                + gpu_util.texture_bytes(self._counts)
                + (gpu_util.texture_bytes(self._packed) if self._packed is not None else 0)
                + gpu_util.texture_bytes(self._visibility, max(len(f.lights), 1))
            ),
            "warnings": [
                f"shadow-volume: {vm.name}: {vm.adjacency.dropped_faces} degenerate or non-finite triangles cast "
                "no shadow"
                for vm in meshes
                if vm.adjacency.dropped_faces
            ]
            + [f"shadow-volume: {name}: its matrix is singular or not finite: it casts no shadow" for name in f.flat],
        }
        if not f.silhouette:
            info["instances_per_light"] = int(sum(vm.n_instances for vm in meshes))
        return info

    def _result(self, f: VolumeFrame) -> TechniqueResult:
        """Step 3: the visibility array, the sidecar's figures and, with ``debug``, the counts and the picture."""
        arrays, images = {}, {}
        if f.settings["debug"] and f.lights:
            arrays["sv_count"] = np.stack(f.counts).astype(np.float32)
            images["volumes"] = debug_image(np.stack(f.counts), np.stack(f.layers), f.lights)
        return TechniqueResult(visibility=self._visibility, arrays=arrays, images=images, info=self._info(f))
