"""Base renderer: real frames through the GPU context, asserting on pixels."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import load_scene

from shadow_addon.core.scene import light_from_placement

pytestmark = pytest.mark.lts  # also on the LTS releases of the version matrix


def test_gpu_context_is_idempotent(gpu_ready):
    from shadow_addon.core.gpu_context import ensure_gpu

    assert ensure_gpu() == gpu_ready
    assert gpu_ready  # e.g. "llvmpipe (LLVM 15.0.6, 256 bits)"


def test_texture_readback_keeps_c_order(gpu_ready):
    """PLATFORM.md: numpy.asarray(Buffer) exposes reversed strides; our reader must not scramble."""
    import gpu

    from shadow_addon.core.gpu_util import buffer_to_numpy, read_texture

    values = np.arange(2 * 3 * 4, dtype=np.float32)
    buf = gpu.types.Buffer("FLOAT", (2, 3, 4), values.reshape(2, 3, 4).tolist())
    np.testing.assert_array_equal(buffer_to_numpy(buf), values.reshape(2, 3, 4))
    tex = gpu.types.GPUTexture((3, 2), format="RGBA32F", data=gpu.types.Buffer("FLOAT", 24, values.tolist()))
    img = read_texture(tex, flip=False)
    np.testing.assert_array_equal(img, values.reshape(2, 3, 4))  # row 0 is the first row uploaded


def _sun_scene(**kw):
    scene = load_scene("dodecahedron.obj", **kw)
    return scene


def test_checker_floor_is_visible(renderer):
    scene = _sun_scene()
    scene.lights = [light_from_placement("sun", scene.center, scene.radius, elev=90, azim=0)]
    frame = renderer.render(scene, scene.camera.view(320, 240), passes=True)
    pos = frame.passes["position"]
    floor = np.isfinite(pos[..., 2]) & (np.abs(pos[..., 2]) < 1e-4)
    cell = np.floor(np.nan_to_num(pos[..., :2]) / scene.objects[1].checker).astype(np.int64)
    odd = ((cell[..., 0] + cell[..., 1]) & 1) == 1
    lum = frame.color[..., :3].mean(axis=-1)
    light_cells, dark_cells = lum[floor & ~odd], lum[floor & odd]
    assert len(light_cells) > 1000 and len(dark_cells) > 1000
    assert np.median(light_cells) > 2.5 * np.median(dark_cells)


def test_surface_facing_light_is_brighter(renderer):
    scene = _sun_scene()
    scene.lights = [light_from_placement("sun", scene.center, scene.radius, elev=20, azim=30)]
    frame = renderer.render(scene, scene.camera.view(320, 240), passes=True)
    n = frame.passes["normal"]
    on_mesh = np.isfinite(n[..., 0]) & (frame.passes["position"][..., 2] > 1e-3)
    ndotl = np.einsum("hwc,c->hw", np.nan_to_num(n), -scene.lights[0].direction)
    lum = frame.color[..., :3].mean(axis=-1)
    facing, away = lum[on_mesh & (ndotl > 0.5)], lum[on_mesh & (ndotl < -0.2)]
    assert len(facing) > 100 and len(away) > 100
    assert facing.mean() > 3 * away.mean()


@pytest.mark.parametrize("channel", [0, 1, 2])
def test_each_light_colour_shows(renderer, channel):
    scene = _sun_scene()
    color = np.full(3, 0.1)
    color[channel] = 1.0
    scene.lights = [light_from_placement("point", scene.center, scene.radius, elev=60, azim=-60, color=color)]
    frame = renderer.render(scene, scene.camera.view(160, 120), passes=True)
    lit = frame.color[np.isfinite(frame.passes["position"][..., 0])][:, :3]
    mean = lit.mean(axis=0)
    assert np.argmax(mean) == channel and mean[channel] > 2 * np.delete(mean, channel).max()


def test_default_rig_has_three_coloured_lights_of_every_placement(renderer):
    scene = load_scene("dodecahedron.obj")
    assert len(scene.lights) == 3
    assert len({tuple(light.color) for light in scene.lights}) == 3
    frame = renderer.render(scene, scene.camera.view(64, 48))
    assert frame.color.shape == (48, 64, 4) and np.isfinite(frame.color).all()


def test_orientation_row_zero_is_the_top(renderer):
    scene = load_scene("dodecahedron.obj")
    frame = renderer.render(scene, scene.camera.view(200, 100), passes=True)
    pos = frame.passes["position"]
    assert np.isnan(pos[0]).all(), "the top row looks at the sky above the floor's far edge"
    assert np.isfinite(pos[-1]).all(), "the bottom row looks at the floor"
    np.testing.assert_allclose(frame.color[0, :, :3], np.broadcast_to(scene.background, (200, 3)), atol=2e-3)


def test_any_mesh_scale_is_framed(renderer, tmp_path):
    from shadow_addon.core.mesh import load_obj
    from shadow_addon.core.scene import scene_from_mesh

    tiny = tmp_path / "tiny.obj"
    lines = open(load_scene.__globals__["asset"]("dodecahedron.obj")).read().splitlines()
    scaled = [
        "v " + " ".join(f"{float(c) * 1e-3:.9g}" for c in ln.split()[1:]) if ln.startswith("v ") else ln for ln in lines
    ]
    tiny.write_text("\n".join(scaled))
    covered = []
    for path in (str(tiny), load_scene.__globals__["asset"]("dodecahedron.obj")):
        mesh, axes = load_obj(path)
        scene = scene_from_mesh(mesh, axes)
        frame = renderer.render(scene, scene.camera.view(160, 120), passes=True)
        covered.append(float((frame.passes["position"][..., 2] > 1e-3).mean()))
    assert covered[0] == pytest.approx(covered[1], abs=1e-3) and covered[0] > 0.05


def test_zero_lights_renders_ambient_and_says_so(renderer):
    scene = load_scene("dodecahedron.obj")
    scene.lights = []
    frame = renderer.render(scene, scene.camera.view(64, 48), passes=True)
    assert any("no lights" in w for w in frame.warnings)
    hit = np.isfinite(frame.passes["position"][..., 0])
    assert np.isfinite(frame.color).all() and frame.color[hit, :3].max() < 0.1


def test_idle_frame_rebuilds_nothing(renderer):
    scene = load_scene("dodecahedron.obj")
    view = scene.camera.view(64, 48)
    renderer.render(scene, view)
    before = dict(renderer.resources.stats)
    renderer.render(scene, view)
    assert dict(renderer.resources.stats) == before


def test_size_beyond_gpu_limit_is_an_error(renderer):
    import gpu

    scene = load_scene("dodecahedron.obj")
    too_big = gpu.capabilities.max_texture_size_get() + 1
    with pytest.raises(ValueError, match="GPU's texture limit"):
        renderer.render(scene, scene.camera.view(too_big, 8))


def test_scene_from_blender(renderer):
    import bpy

    from shadow_addon.bridge.sync import scene_from_blender

    bpy.ops.wm.read_factory_settings(use_empty=False)  # default cube, light, camera
    try:
        bl = bpy.context.scene
        scene = scene_from_blender(bl, bpy.context.evaluated_depsgraph_get(), 160, 120)
        assert [o.mesh.name for o in scene.objects] == ["Cube"]
        assert [light.type for light in scene.lights] == ["point"]
        np.testing.assert_allclose(scene.lights[0].position, bpy.data.objects["Light"].location, atol=1e-6)
        frame = renderer.render(scene, scene.camera.view(160, 120), passes=True)
        hit = np.isfinite(frame.passes["position"][..., 0])
        assert 0.05 < hit.mean() < 0.8  # the cube is in view, not filling it
    finally:
        bpy.ops.wm.read_factory_settings(use_empty=True)


def test_texture_array_readback_reads_every_layer(gpu_ready):
    """GPUTexture.read() on an array returns only layer 0 in 5.0.1; read_array must read all."""
    import gpu

    from shadow_addon.core import compat
    from shadow_addon.render.renderer import read_array

    tex = gpu.types.GPUTexture((4, 3), layers=3, format="R32F")
    for i in range(3):
        fb = gpu.types.GPUFrameBuffer(color_slots=(compat.layer_attachment(tex, i),))
        with fb.bind():
            fb.clear(color=(float(i + 1), 0.0, 0.0, 0.0))
    a = read_array(tex, 3)
    assert a.shape == (3, 3, 4)
    assert [float(v) for v in a[:, 0, 0]] == [1.0, 2.0, 3.0]


@pytest.mark.parametrize("mirror", [False, True])
def test_gbuffer_normals_face_the_camera_and_the_outside(renderer, mirror):
    """Normals point out of a closed mesh (towards the camera on what it sees), mirrored or not."""
    scene = load_scene("dodecahedron.obj")
    obj = scene.objects[0]
    if mirror:  # Blender's scale -1: outside faces wind clockwise on screen
        obj.matrix = np.diag([-1.0, 1.0, 1.0, 1.0]) @ obj.matrix
    view = scene.camera.view(160, 120)
    frame = renderer.render(scene, view, passes=True)
    pos, nor = frame.passes["position"], frame.passes["normal"]
    on_mesh = np.isfinite(pos[..., 0]) & (pos[..., 2] > 1e-3)
    to_cam = view.position - pos[on_mesh]
    outward = pos[on_mesh] - scene.center  # a convex solid: outside is away from its centre
    assert on_mesh.sum() > 500
    assert (np.einsum("ij,ij->i", nor[on_mesh], to_cam) > 0).mean() > 0.99
    assert (np.einsum("ij,ij->i", nor[on_mesh], outward) > 0).mean() > 0.99


def test_shadow_factor_is_the_shadowed_over_the_lit_frame(renderer):
    """``factor=True``: lum(frame) / lum(frame without shadows and AO) on surfaces, 1 off them; pass counters."""
    scene = load_scene("dodecahedron.obj")
    view = scene.camera.view(160, 120)
    before = dict(renderer.passes_run)
    shaded = renderer.render(scene, view, "shadow-map", factor=True, passes=True)
    ran = {k: v - before.get(k, 0) for k, v in renderer.passes_run.items() if v != before.get(k, 0)}
    assert ran == {"gbuffer": 1, "shadow-map": 1, "composite": 1, "factor": 1}
    lit = renderer.render(scene, view, "none")
    luma = np.array([0.2126, 0.7152, 0.0722])
    on = shaded.color[..., 3] > 0
    expected = np.ones(on.shape, np.float32)
    den = lit.color[..., :3] @ luma
    ok = on & (den > 1e-6)
    expected[ok] = np.clip((shaded.color[..., :3] @ luma)[ok] / den[ok], 0, 1)
    factor = shaded.passes["factor"]
    assert factor.shape == on.shape
    np.testing.assert_allclose(factor, expected, atol=2e-3)  # fp16 colour and factor
    assert np.all(factor[~on] == 1.0)
    assert np.mean(factor[on] < 0.8) > 0.05  # the three lights' shadows are there
    # no shadow or AO technique: the factor is 1 and no extra composite runs
    before = dict(renderer.passes_run)
    renderer.render(scene, view, "none", factor=True)
    assert renderer.passes_run["composite"] == before["composite"] + 1
    from shadow_addon.core.gpu_util import read_texture

    assert np.all(read_texture(renderer.factor_texture) == 1.0)


@pytest.mark.parametrize("technique", ["shadow-map", "ssao+shadow-volume", "none"])
def test_factor_alone_in_one_pass_is_the_factor_of_the_two_composites(renderer, technique):
    """``color=False`` (the overlay's frames while the view moves): the factor from one pass equals the one divided
    from the two composites (up to their fp16 colours), and no composite runs; blended objects take the two."""
    import dataclasses

    from shadow_addon.core.scene import Material

    scene = load_scene("dodecahedron.obj")
    view = scene.camera.view(160, 120)
    both = renderer.render(scene, view, technique, factor=True, passes=True).passes["factor"]
    before = dict(renderer.passes_run)
    one = renderer.render(scene, view, technique, factor=True, color=False, passes=True, read_color=False)
    ran = {k: v - before.get(k, 0) for k, v in renderer.passes_run.items() if v != before.get(k, 0)}
    assert "composite" not in ran and ran["factor"] == 1, ran
    np.testing.assert_allclose(one.passes["factor"], both, atol=2e-3)
    if technique != "none":
        assert np.mean(both < 0.8) > 0.02  # there is something to darken
    glass = Material("glass", color=np.array([0.8, 0.8, 0.9]), alpha=0.4, blend="blend")
    scene.objects[0] = dataclasses.replace(scene.objects[0], materials=[glass])
    before = dict(renderer.passes_run)
    renderer.render(scene, view, technique, factor=True, color=False)
    assert renderer.passes_run["composite"] == before["composite"] + 1


def test_big_closed_meshes_are_drawn_without_back_faces_and_the_same(renderer, monkeypatch):
    """A single mesh of CULL_TRIANGLES or more, closed and facing out, seen from outside its box: the G-buffer
    culls its back faces (passes/gbuffer.py) and every pass is the same as with every face drawn; from inside
    its box, or turned inside out, nothing is culled."""
    import dataclasses

    from shadow_addon.core.mesh import TriMesh
    from shadow_addon.core.scene import camera_from_placement, scene_from_mesh
    from shadow_addon.core.synthetic import sphere_for
    from shadow_addon.core.view import View, orthographic
    from shadow_addon.passes import gbuffer

    limit = gbuffer.CULL_TRIANGLES
    ball = sphere_for(limit)
    scene = scene_from_mesh(ball, np.eye(4), n_lights=2)
    view = scene.camera.view(96, 72)

    def passes(at):
        monkeypatch.setattr(gbuffer, "CULL_TRIANGLES", at)
        before = renderer.resources.stats["gbuffer_back_culled"]
        frame = renderer.render(scene, view, "shadow-map", passes=True)
        return frame, renderer.resources.stats["gbuffer_back_culled"] - before

    def same(view):
        chunks = renderer.resources.stats["gbuffer_chunks_culled"]
        culled, n = passes(limit)
        assert renderer.resources.stats["gbuffer_chunks_culled"] > chunks  # (core/spatial.py: whole chunks left out)
        every, m = passes(10**12)
        assert (n, m) == (1, 0)
        for name in ("position", "normal", "albedo", "visibility"):
            np.testing.assert_array_equal(culled.passes[name], every.passes[name], err_msg=name)
        np.testing.assert_array_equal(culled.color, every.color)

    same(view)
    # mirrored and squashed (facing is tested in mesh coordinates), then seen through an orthographic camera
    squashed = scene.objects[0].matrix.copy()
    squashed[:3, :3] = squashed[:3, :3] @ np.diag([-1.3, 0.8, 1.0])
    scene.objects[0] = dataclasses.replace(scene.objects[0], matrix=squashed)
    same(view)
    half = 1.5 * scene.radius
    view = View(96, 72, view.view_matrix, orthographic(-half * 4 / 3, half * 4 / 3, -half, half, 0.05, 100.0))
    same(view)
    scene.camera = camera_from_placement(scene.center, scene.radius, elev=20.0, azim=30.0, dist=0.3)
    view = scene.camera.view(96, 72)
    assert passes(limit)[1] == 0  # the camera in the box
    scene.objects[0] = dataclasses.replace(scene.objects[0], mesh=TriMesh(ball.positions, ball.triangles[:, ::-1]))
    scene.camera = camera_from_placement(scene.center, scene.radius, elev=20.0, azim=30.0, dist=3.0)
    view = scene.camera.view(96, 72)
    assert passes(limit)[1] == 0  # inside out


def test_vertex_colours_are_the_albedo(renderer, tmp_path):
    """An OBJ whose every vertex has a colour (``v x y z r g b``, sRGB) renders with those colours, linear."""
    from shadow_addon.core.mesh import load_obj
    from shadow_addon.core.scene import camera_from_placement, scene_from_mesh

    path = tmp_path / "coloured.obj"
    path.write_text(
        "v -1 -1 0 1 0 0\nv 1 -1 0 1 0 0\nv 1 1 0 0 0.5 0\nv -1 1 0 0 0.5 0\nf 1 2 3\nf 1 3 4\n", encoding="utf-8"
    )
    mesh, axes = load_obj(str(path), keep_axes=True)
    assert mesh.colors is not None and np.allclose(mesh.colors[0], (1.0, 0.0, 0.0))
    scene = scene_from_mesh(mesh, axes, n_lights=1)
    scene.objects = scene.objects[:1]  # no floor
    scene.camera = camera_from_placement(scene.center, scene.radius, elev=89.0, azim=-90.0)
    albedo = renderer.render(scene, scene.camera.view(64, 48), passes=True).passes["albedo"]
    hit = np.isfinite(albedo[..., 0])
    assert hit.mean() > 0.1
    a = albedo[hit]
    half_green = ((0.5 + 0.055) / 1.055) ** 2.4  # sRGB 0.5 decoded
    assert a[:, 2].max() < 1e-3 and a[:, 0].max() > 0.9 and a[:, 1].max() == pytest.approx(half_green, abs=0.02)
    assert np.all(np.abs(a[:, 0] / max(a[:, 0].max(), 1e-6) + a[:, 1] / half_green - 1.0) < 0.05)
