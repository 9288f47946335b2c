"""Blender's own engines on our scenes: Workbench (stencil shadow volumes), EEVEE, Cycles.

For benchmarks and comparison sheets: the same scene, camera, lights and resolution,
rendered in a throw-away Blender scene (the user's scenes are not touched), read back
as linear float images through a temporary OpenEXR file.

Peer *visibility* is measured the way it is defined for our techniques: for light i,
the engine renders that light alone twice, with shadows and without (objects'
``visible_shadow`` off in Cycles, the light's ``use_shadow`` off in EEVEE, the shading
option in Workbench), and visibility is the ratio of the two (shading cancels out).
Peer *AO* replaces every material by an emission of the Ambient Occlusion node with our
radius, so the image is the engine's AO itself.
"""

from __future__ import annotations

import os
import tempfile
import time

import bpy
import numpy as np

from ..bridge import scene_build
from ..core import compat
from ..output import files

ENGINES = {"workbench": "BLENDER_WORKBENCH", "eevee": "BLENDER_EEVEE", "cycles": "CYCLES"}


class PeerScene:
    """A temporary Blender scene holding a copy of a core Scene; use as a context manager."""

    def __init__(self, scene, width: int, height: int):
        self.scene, self.width, self.height = scene, width, height
        self.bl = bpy.data.scenes.new("__stk_peer")
        self.made = scene_build.build(scene, self.bl, width, height, prefix="__stkpeer_")
        world = bpy.data.worlds.new("__stk_peer_world")
        world.color = (0.0, 0.0, 0.0)
        if world.node_tree is not None:  # a node world (Blender 5 always) lights the scene grey
            for node in world.node_tree.nodes:
                if node.type == "BACKGROUND":
                    node.inputs["Strength"].default_value = 0.0
        self.bl.world = world
        self.bl.view_settings.view_transform = "Standard"
        self.bl.view_settings.look = "None"
        self.bl.render.film_transparent = False
        self.bl.render.image_settings.file_format = "OPEN_EXR"
        self.bl.render.image_settings.color_depth = "32"
        self._tmpdir = tempfile.mkdtemp(prefix="stk_peer_")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.free()

    def free(self):
        world = self.bl.world
        scene_build.remove(self.made)
        bpy.data.scenes.remove(self.bl)
        if world is not None and world.users == 0:
            bpy.data.worlds.remove(world)
        for f in os.listdir(self._tmpdir):
            os.unlink(os.path.join(self._tmpdir, f))
        os.rmdir(self._tmpdir)

    # -- engine set-up ------------------------------------------------------------------------------
    def configure(self, engine: str, samples: int = 16) -> None:
        sc = self.bl
        sc.render.engine = compat.engine_id(ENGINES[engine])
        if engine == "cycles":
            sc.cycles.device = "CPU"
            sc.cycles.samples = samples
            sc.cycles.use_adaptive_sampling = False
            sc.cycles.use_denoising = False
            sc.cycles.max_bounces = 0  # direct light only: comparable with a rasteriser
            sc.cycles.seed = 0
        elif engine == "eevee":
            sc.eevee.taa_render_samples = samples
        else:
            shading = sc.display.shading
            shading.light = "STUDIO"
            shading.color_type = "MATERIAL"
            shading.show_shadows = True
            shading.shadow_intensity = 1.0

    def render(self) -> tuple[np.ndarray, float]:
        """Render the current set-up; return ((H, W, 4) float32 linear, row 0 at the top; seconds)."""
        path = os.path.join(self._tmpdir, "frame.exr")
        self.bl.render.filepath = path
        start = time.perf_counter()
        bpy.ops.render.render(scene=self.bl.name, write_still=True)
        seconds = time.perf_counter() - start
        return files.read_image(path), seconds

    def time_frame(self) -> float:
        """Seconds of one render of the current set-up, the image left in Blender's Render Result
        (no file written: what a user waits for after F12)."""
        start = time.perf_counter()
        bpy.ops.render.render(scene=self.bl.name, write_still=False)
        return time.perf_counter() - start

    # -- measurements --------------------------------------------------------------------------------
    def frame(self, engine: str, samples: int = 16) -> tuple[np.ndarray, float]:
        """A normal frame of the whole scene (all lights, shadows on)."""
        self.configure(engine, samples)
        return self.render()

    def visibility(self, engine: str, index: int, samples: int = 16) -> np.ndarray:
        """Visibility of light ``index`` (H, W): shadowed / unshadowed render of that light alone."""
        self.configure(engine, samples)
        lights = self.made["lights"]
        for i, ob in enumerate(lights):
            ob.hide_render = i != index
        try:
            if engine == "workbench":
                self._aim_workbench_light(index)
                lit, _ = self.render()
                self.bl.display.shading.show_shadows = False
                free, _ = self.render()
            else:
                lit, _ = self.render()
                self._shadows(False)
                free, _ = self.render()
                self._shadows(True)
        finally:
            for ob in lights:
                ob.hide_render = False
        a, b = lit[..., :3].mean(axis=-1), free[..., :3].mean(axis=-1)
        ratio = np.where(b > 1e-6, a / np.maximum(b, 1e-6), np.nan)
        if engine == "workbench":
            # Workbench's shadow option also dims lit surfaces by a constant: normalise by the lit level
            ratio = ratio / max(float(np.nanpercentile(ratio, 95)), 1e-6)
        return np.clip(ratio, 0.0, 1.0).astype(np.float32)

    def _shadows(self, on: bool) -> None:
        for ob in self.made["objects"]:
            ob.visible_shadow = on
        for ob in self.made["lights"]:
            ob.data.use_shadow = on

    def _aim_workbench_light(self, index: int) -> None:
        """Workbench casts one directional shadow from ``display.light_direction``.

        That vector points towards the light in *view* space (measured: the world-space
        reading mismatched 89% of pixels, the view-space one 4%).  A point or spot light
        is approximated by the direction from the scene centre.
        """
        light = self.scene.lights[index]
        if light.type == "sun":
            to_light = -light.direction
        else:
            to_light = light.position - self.scene.center
            to_light = to_light / np.linalg.norm(to_light)
        view_dir = self.scene.camera.view_matrix[:3, :3] @ to_light
        self.bl.display.light_direction = tuple(float(c) for c in view_dir)

    def ambient_occlusion(self, engine: str, radius: float, samples: int = 64) -> np.ndarray:
        """The engine's AO (H, W), 1 = open: every material becomes an AO-node emission."""
        self.configure(engine, samples)
        saved = []
        ao_mat = bpy.data.materials.new("__stk_peer_ao")
        if ao_mat.node_tree is None:  # Blender 4.x
            ao_mat.use_nodes = True
        nt = ao_mat.node_tree
        nt.nodes.clear()
        ao = nt.nodes.new("ShaderNodeAmbientOcclusion")
        ao.samples = min(samples, 128)
        ao.inputs["Distance"].default_value = radius
        ao.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
        emit = nt.nodes.new("ShaderNodeEmission")
        out = nt.nodes.new("ShaderNodeOutputMaterial")
        nt.links.new(ao.outputs["AO"], emit.inputs["Strength"])
        nt.links.new(emit.outputs["Emission"], out.inputs["Surface"])
        try:
            for ob in self.made["objects"]:
                saved.append(ob.data.materials[0])
                ob.data.materials[0] = ao_mat
            for ob in self.made["lights"]:
                ob.hide_render = True
            img, _ = self.render()
        finally:
            for ob, m in zip(self.made["objects"], saved):
                ob.data.materials[0] = m
            for ob in self.made["lights"]:
                ob.hide_render = False
            bpy.data.materials.remove(ao_mat)
        return img[..., :3].mean(axis=-1).astype(np.float32)
