"""What a Blender user's materials and objects show (issue 22): emission, colour attributes, holdouts.

Each scene is built with ``bpy`` in a fresh file and read the way F12 reads it
(``scene_from_blender(render=True)``); Cycles (direct light, 0 bounces) or Workbench renders the
very same scene as the reference:

- emission: a Principled BSDF's Emission Color x Strength and an Emission shader are added unlit,
  in linear light, as Cycles shows them to the camera (within 10 % per channel);
- colour attributes in the point and corner domains through a Color Attribute node into Base Color:
  the albedo Workbench's Attribute view shows (chroma within 0.05);
- holdouts (an object's Holdout, a collection set to Holdout): alpha 0 where they cover, as in
  Cycles (alpha IoU >= 0.98), while they still hide what is behind them and cast shadows.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_area_lights import _diffuse
from test_blender_scenes import _erode, _read, _render_engine, _solo_masks

from shadow_addon.reference.scenes import H, W
from shadow_addon.reference.scenes import camera as _camera
from shadow_addon.reference.scenes import link as _link
from shadow_addon.reference.scenes import mesh_object as _mesh_object


@pytest.fixture
def fresh(gpu_ready):
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield bpy.context.scene
    bpy.ops.wm.read_factory_settings(use_empty=True)


def _sun(scene, energy=2.0, angle=0.0):
    import bpy

    data = bpy.data.lights.new("Sun", "SUN")
    data.energy, data.angle = energy, angle
    sun = _link(scene, bpy.data.objects.new("Sun", data))
    sun.rotation_euler = (np.radians(35), np.radians(10), np.radians(30))
    return sun


def _black_world(scene):
    from shadow_addon.bridge import scene_build

    scene.world = scene_build.world("Black", (0.0, 0.0, 0.0))


def _emitters(scene):
    """A floor, a Principled cube that also emits, and an Emission-shader sphere, under one sun."""
    import bpy

    _mesh_object(scene, "Floor", bpy.ops.mesh.primitive_plane_add, (0, 0, 0), _diffuse("F", (0.6, 0.6, 0.6)), size=8)
    glow = _diffuse("Glow", (0.2, 0.4, 0.7))
    bsdf = next(n for n in glow.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Emission Color"].default_value = (1.0, 0.5, 0.1, 1.0)
    bsdf.inputs["Emission Strength"].default_value = 0.8
    _mesh_object(scene, "Glow", bpy.ops.mesh.primitive_cube_add, (-1.0, 0, 0.5), glow, size=1.0)
    lamp = bpy.data.materials.new("Lamp")
    if lamp.node_tree is None:
        lamp.use_nodes = True
    nt = lamp.node_tree
    nt.nodes.remove(next(n for n in nt.nodes if n.type == "BSDF_PRINCIPLED"))
    em = nt.nodes.new("ShaderNodeEmission")
    em.inputs["Color"].default_value = (0.3, 0.9, 0.4, 1.0)
    em.inputs["Strength"].default_value = 2.5
    nt.links.new(em.outputs["Emission"], next(n for n in nt.nodes if n.type == "OUTPUT_MATERIAL").inputs["Surface"])
    _mesh_object(scene, "Lamp", bpy.ops.mesh.primitive_uv_sphere_add, (1.2, 0.3, 0.6), lamp, radius=0.6)
    _sun(scene)
    _black_world(scene)
    _camera(scene, (0.3, -6.0, 3.0), target=(0.0, 0.0, 0.5), lens=40.0)


@pytest.mark.slow
def test_emission_is_added_unlit_as_cycles_shows_it(fresh, renderer, tmp_path):
    _emitters(fresh)
    scene = _read(fresh)
    assert not scene.warnings, scene.warnings
    mats = {o.name: o.materials[0] for o in scene.objects}
    assert np.allclose(mats["Glow"].emission, (0.8, 0.4, 0.08)) and np.allclose(mats["Lamp"].color, 0.0)
    view = scene.camera.view(W, H)
    frame = renderer.render(scene, view, "shadow-map", passes=True)
    cycles = _render_engine(fresh, "CYCLES", tmp_path, "cycles_emission", samples=32)
    masks = _solo_masks(renderer, scene, view)
    hit = np.isfinite(frame.passes["position"][..., 0])
    for name in ("Glow", "Lamp"):
        inner = _erode(masks[name]) & hit
        ours, theirs = frame.color[inner][:, :3].mean(axis=0), cycles[inner][:, :3].mean(axis=0)
        rel = np.abs(ours - theirs) / np.maximum(theirs, 0.02)
        print(name, ours, theirs, rel)
        assert rel.max() < 0.10, (name, ours, theirs)


def _coloured_mesh(scene, domain: str):
    """A subdivided plane whose colour attribute is a hue ramp in ``domain``; a Color Attribute node reads it."""
    import bpy

    bpy.ops.mesh.primitive_grid_add(x_subdivisions=6, y_subdivisions=6, size=3.0, location=(0, 0, 0))
    obj = bpy.context.active_object
    me = obj.data
    attr = me.color_attributes.new("Paint", "FLOAT_COLOR" if domain == "POINT" else "BYTE_COLOR", domain)
    n = len(attr.data)
    t = np.linspace(0.0, 1.0, n)
    rgba = np.stack([t, 1.0 - t, 0.5 + 0.5 * np.sin(7 * t), np.ones(n)], axis=1).astype(np.float32)
    attr.data.foreach_set("color", rgba.ravel())
    me.color_attributes.active_color = attr
    mat = _diffuse("Painted", (0.5, 0.5, 0.5))
    node = mat.node_tree.nodes.new("ShaderNodeVertexColor")
    node.layer_name = "Paint"
    bsdf = next(x for x in mat.node_tree.nodes if x.type == "BSDF_PRINCIPLED")
    mat.node_tree.links.new(node.outputs["Color"], bsdf.inputs["Base Color"])
    me.materials.append(mat)
    _camera(scene, (0.0, -0.01, 5.0), target=(0.0, 0.0, 0.0), lens=35.0)
    return obj


def _chroma(rgb: np.ndarray) -> np.ndarray:
    return rgb / np.maximum(rgb.sum(axis=-1, keepdims=True), 1e-6)


@pytest.mark.parametrize("domain", ["POINT", "CORNER"])
def test_colour_attributes_reach_the_albedo(fresh, renderer, tmp_path, domain):
    """The G-buffer's albedo is the colour attribute Workbench shows (Attribute colour, flat light)."""
    _coloured_mesh(fresh, domain)
    scene = _read(fresh)
    assert not scene.warnings, scene.warnings
    frame = renderer.render(scene, scene.camera.view(W, H), "none", passes=True)
    fresh.display.shading.light = "FLAT"
    fresh.display.shading.color_type = "VERTEX"
    fresh.display.render_aa = "OFF"
    wb = _render_engine(fresh, "BLENDER_WORKBENCH", tmp_path, f"workbench_{domain}")
    hit = _erode(np.isfinite(frame.passes["position"][..., 0]))
    albedo = frame.passes["albedo"][hit]
    theirs = wb[hit][:, :3]
    assert albedo.std(axis=0).max() > 0.1  # a ramp, not one colour
    err = np.abs(_chroma(albedo) - _chroma(theirs)).max(axis=-1)
    print(domain, "chroma error mean", err.mean(), "p99", np.percentile(err, 99))
    assert err.mean() < 0.05 and np.percentile(err, 95) < 0.05


def _holdouts(scene):
    """A floor, a ball made a holdout object and a cube in a holdout collection, under a sun."""
    import bpy

    _mesh_object(scene, "Floor", bpy.ops.mesh.primitive_plane_add, (0, 0, 0), _diffuse("F", (0.6, 0.6, 0.6)), size=8)
    ball = _mesh_object(
        scene, "Ball", bpy.ops.mesh.primitive_uv_sphere_add, (-1.0, 0, 0.7), _diffuse("B", (0.8, 0.2, 0.2)), radius=0.7
    )
    ball.is_holdout = True
    coll = bpy.data.collections.new("Cutout")
    scene.collection.children.link(coll)
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(1.2, 0.2, 0.5))
    cube = bpy.context.active_object
    for c in list(cube.users_collection):
        c.objects.unlink(cube)
    coll.objects.link(cube)
    scene.view_layers[0].layer_collection.children["Cutout"].holdout = True
    _sun(scene)
    _black_world(scene)
    _camera(scene, (0.3, -6.0, 3.0), target=(0.0, 0.0, 0.5), lens=40.0)


@pytest.mark.slow
@pytest.mark.parametrize("transparent", [False, True])
def test_holdouts_are_transparent_and_still_cast_shadows(fresh, renderer, tmp_path, transparent):
    from shadow_addon.blender.engine import combined_pixels

    _holdouts(fresh)
    fresh.render.film_transparent = transparent
    scene = _read(fresh)
    assert sorted(o.name for o in scene.objects if o.holdout) == ["Ball", "Cube"]
    frame = renderer.render(scene, scene.camera.view(W, H), "shadow-map", passes=True)
    ours = combined_pixels(frame.color.copy(), transparent).reshape(H, W, 4)[::-1]  # back to row 0 at the top
    cycles = _render_engine(fresh, "CYCLES", tmp_path, f"cycles_holdout_{transparent}", samples=16)
    a, b = ours[..., 3] < 0.5, cycles[..., 3] < 0.5
    iou = (a & b).sum() / max((a | b).sum(), 1)
    print("holdout alpha IoU", iou, a.sum(), b.sum())
    assert a.sum() > 0.05 * a.size and iou >= 0.98
    assert np.abs(ours[a][:, :3]).max() == 0.0  # nothing shows through a holdout
    # the holdouts still cast shadows: the floor next to them is darker than the same floor without them
    vis = frame.passes["visibility"][0]
    floor = _erode(np.isfinite(frame.passes["position"][..., 0])) & ~a
    assert (vis[floor] < 0.5).mean() > 0.02
