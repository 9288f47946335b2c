"""Transparency as a Blender user sets it up (issue 22), against Cycles (direct light, 0 bounces).

- A Blended plane of constant Alpha 0.25 in front of a red cube: the transparency pass draws it over
  the composite, so the cube shows through it as Cycles shows it (within 0.1 per channel).
- A plane whose Alpha is an image's checker alpha (Dithered, Blender's default): the G-buffer and
  the shadow maps' depth pass cut it where the opacity is below 0.5, so its shadow is a checker
  (lit share under it within 10 % of Cycles').
"""

from __future__ import annotations

import numpy as np
import pytest
from test_area_lights import _diffuse
from test_blender_materials import _black_world, _sun
from test_blender_scenes import _erode, _read, _render_engine

from shadow_addon.reference.scenes import H, W
from shadow_addon.reference.scenes import camera as _camera
from shadow_addon.reference.scenes import mesh_object as _mesh_object


@pytest.fixture
def fresh(gpu_ready):
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield bpy.context.scene
    bpy.ops.wm.read_factory_settings(use_empty=True)


def _bsdf(mat):
    return next(n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")


@pytest.mark.slow
def test_a_blended_plane_shows_what_is_behind_it(fresh, renderer, tmp_path):
    import bpy

    _mesh_object(fresh, "Floor", bpy.ops.mesh.primitive_plane_add, (0, 0, 0), _diffuse("F", (0.6, 0.6, 0.6)), size=8)
    _mesh_object(
        fresh, "Red", bpy.ops.mesh.primitive_cube_add, (0, 1.0, 0.6), _diffuse("R", (0.8, 0.05, 0.05)), size=1.2
    )
    glass = _diffuse("Glass", (0.2, 0.3, 0.9))
    _bsdf(glass).inputs["Alpha"].default_value = 0.25
    glass.surface_render_method = "BLENDED"
    pane = _mesh_object(fresh, "Pane", bpy.ops.mesh.primitive_plane_add, (0, -0.6, 0.9), glass, size=2.4)
    pane.rotation_euler = (np.radians(90), 0, 0)
    _sun(fresh)
    _black_world(fresh)
    _camera(fresh, (0.0, -6.0, 1.6), target=(0.0, 0.0, 0.7), lens=40.0)
    scene = _read(fresh)
    mat = next(o for o in scene.objects if o.name == "Pane").materials[0]
    assert mat.blend == "blend" and mat.alpha == pytest.approx(0.25)
    frame = renderer.render(scene, scene.camera.view(W, H), "shadow-map", passes=True)
    cycles = _render_engine(fresh, "CYCLES", tmp_path, "cycles_blend", samples=64)
    # where the pane covers the red cube: the G-buffer's surface is the cube (the pane is not in it)
    albedo = frame.passes["albedo"]
    red = _erode(np.isfinite(albedo[..., 0]) & (albedo[..., 0] > 0.7) & (albedo[..., 1] < 0.1))
    assert red.sum() > 200
    ours, theirs = frame.color[red][:, :3].mean(axis=0), cycles[red][:, :3].mean(axis=0)
    print("through the pane", ours, theirs)
    assert np.abs(ours - theirs).max() < 0.1, (ours, theirs)
    assert theirs[2] > 0.02 and ours[2] > 0.02  # the pane's blue is in both


def _checker_alpha_image(n=8):
    import bpy

    img = bpy.data.images.new("CheckerAlpha", n, n, alpha=True)
    yy, xx = np.mgrid[0:n, 0:n]
    a = ((xx + yy) % 2).astype(np.float32)
    px = np.stack([np.ones_like(a), np.ones_like(a), np.ones_like(a), a], axis=-1)
    img.pixels.foreach_set(px.ravel())
    img.pack()
    return img


@pytest.mark.slow
def test_an_alpha_checker_plane_casts_a_checker_shadow(fresh, renderer, tmp_path):
    import bpy

    _mesh_object(fresh, "Floor", bpy.ops.mesh.primitive_plane_add, (0, 0, 0), _diffuse("F", (0.6, 0.6, 0.6)), size=8)
    leaf = _diffuse("Leaf", (0.3, 0.6, 0.2))
    tex = leaf.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = _checker_alpha_image(), "Closest"
    leaf.node_tree.links.new(tex.outputs["Alpha"], _bsdf(leaf).inputs["Alpha"])
    _mesh_object(fresh, "Leaf", bpy.ops.mesh.primitive_plane_add, (0.4, 0.3, 1.2), leaf, size=1.6)
    sun = _sun(fresh)
    sun.rotation_euler = (np.radians(20), np.radians(5), 0.0)
    _black_world(fresh)
    _camera(fresh, (0.0, -5.0, 4.5), target=(0.3, 0.4, 0.0), lens=35.0)

    def shares(engine_render):
        sun.data.use_shadow = True
        lit = engine_render("on")
        sun.data.use_shadow = False
        unshadowed = engine_render("off")
        sun.data.use_shadow = True
        return lit[..., :3].mean(-1) / np.maximum(unshadowed[..., :3].mean(-1), 1e-6)

    def ours(tag):
        scene = _read(fresh)
        return renderer.render(scene, scene.camera.view(W, H), "shadow-map", passes=True).color

    scene = _read(fresh)
    leaf_mat = next(o for o in scene.objects if o.name == "Leaf").materials[0]
    assert leaf_mat.blend == "clip" and leaf_mat.alpha_image is not None
    frame = renderer.render(scene, scene.camera.view(W, H), "shadow-map", passes=True)
    floor = _erode(np.isfinite(frame.passes["position"][..., 0]) & (np.abs(frame.passes["position"][..., 2]) < 1e-3))
    share_ours = shares(ours)
    share_cycles = shares(lambda tag: _render_engine(fresh, "CYCLES", tmp_path, f"cycles_leaf_{tag}", samples=32))
    # the leaf's shadow region: where an opaque leaf would shade the floor (Cycles, made opaque)
    leaf_obj = bpy.data.objects["Leaf"]
    leaf_obj.data.materials[0] = _diffuse("Opaque", (0.3, 0.6, 0.2))
    solid = shares(lambda tag: _render_engine(fresh, "CYCLES", tmp_path, f"cycles_solid_{tag}", samples=16))
    region = floor & (solid < 0.5)
    assert region.sum() > 300
    a, b = share_ours[region].mean(), share_cycles[region].mean()
    print("lit share under the checker leaf: ours", a, "Cycles", b)
    assert 0.3 < b < 0.7 and abs(a - b) <= 0.1 * b
    assert share_ours[region].std() > 0.3  # a checker of light and shadow, not a uniform grey
