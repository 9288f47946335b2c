"""The render engine's output as Blender users expect it: Film > Transparent, and animations that reuse work.

One child process (this file with ``--child``) installs the zip as a user would and renders
with ``SHADOW_TOOLKIT``:

- Film > Transparent on and off; Workbench with flat shading, no anti-aliasing and Film >
  Transparent gives the object coverage independently (alpha 0 off objects);
- a 10-frame animation of a static scene of about 100k triangles: the job's counts
  (``state.RENDER_JOB.last``, the job's own) say how many renderers were made, meshes read and
  batches built (the renderer and caches of the renders before are kept: see test_engine_persist.py);
- a 3-frame animation of a deforming object (a shape key): each frame must match Render
  Image of that frame, which reads the scene afresh.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np
import pytest
from conftest import no_error, png16, recorder

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PKG = "bl_ext.user_default.shadow_toolkit"
W, H = 160, 120


def _child(zip_path: str, out_dir: str) -> None:
    import importlib

    import bpy

    rec: dict = {"errors": {}}

    check = recorder(rec)

    assert bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True) == {
        "FINISHED"
    }
    state = importlib.import_module(PKG + ".shadow_addon.blender.state")

    def S():  # noqa: N802
        return bpy.context.scene

    def setup(engine="SHADOW_TOOLKIT", size=(W, H)):
        s = S()
        s.render.resolution_x, s.render.resolution_y, s.render.resolution_percentage = *size, 100
        s.render.engine = engine
        s.view_settings.view_transform = "Standard"
        s.render.dither_intensity = 0.0
        s.render.image_settings.file_format = "PNG"
        s.render.image_settings.color_mode = "RGBA"
        return s

    def demo():
        for o in list(bpy.data.objects):
            bpy.data.objects.remove(o)
        bpy.ops.shadowtk.add_demo_scene()
        s = setup()
        s.shadow_toolkit.technique = "shadow-map"
        return s

    @check("transparent")
    def _():
        s = demo()
        for o in s.objects:  # the floor would cover the whole view: leave background to see
            if o.type == "MESH" and "Dodecahedron" not in o.name:
                o.hide_render = True
        for transparent in (True, False):
            s.render.film_transparent = transparent
            s.render.filepath = os.path.join(out_dir, f"engine_transparent_{transparent}.png")
            bpy.ops.render.render(write_still=True)
        setup("BLENDER_WORKBENCH")
        s.display.shading.light = "FLAT"
        s.display.shading.color_type = "OBJECT"
        s.display.render_aa = "OFF"
        s.render.film_transparent = True
        s.render.filepath = os.path.join(out_dir, "workbench_transparent.png")
        bpy.ops.render.render(write_still=True)
        s.render.film_transparent = False

    @check("static_animation")
    def _():
        for o in list(bpy.data.objects):
            bpy.data.objects.remove(o)
        s = setup(size=(64, 48))
        bpy.ops.mesh.primitive_uv_sphere_add(segments=256, ring_count=200, location=(0, 0, 1))
        bpy.ops.mesh.primitive_plane_add(size=8)
        bpy.ops.object.light_add(type="SUN", location=(2, -2, 5))
        bpy.ops.object.camera_add(location=(0, -6, 3), rotation=(1.2, 0, 0))
        s.camera = bpy.context.active_object
        s.shadow_toolkit.technique = "shadow-map"
        rec["static_triangles"] = sum(
            len(o.data.loops) - 2 * len(o.data.polygons) for o in s.objects if o.type == "MESH"
        )
        s.frame_start, s.frame_end = 1, 10
        s.render.filepath = os.path.join(out_dir, "static_")
        start = time.perf_counter()
        bpy.ops.render.render(animation=True)
        rec["static_seconds"] = time.perf_counter() - start
        rec["static_job"] = dict(state.RENDER_JOB.last)
        rec["job_kept_after_animation"] = state.RENDER_JOB.renderer is not None and bool(state.RENDER_JOB.syncs)
        rec["static_files"] = sorted(f for f in os.listdir(out_dir) if f.startswith("static_"))

    @check("deforming_animation")
    def _():
        s = demo()
        s.render.film_transparent = False
        dodeca = next(o for o in s.objects if "Dodecahedron" in o.name)
        dodeca.shape_key_add(name="Basis")
        grow = dodeca.shape_key_add(name="Grow")
        for p in grow.data:
            p.co.z *= 1.8
        grow.value = 0.0
        grow.keyframe_insert("value", frame=1)
        grow.value = 1.0
        grow.keyframe_insert("value", frame=3)
        s.frame_start, s.frame_end = 1, 3
        s.render.filepath = os.path.join(out_dir, "deform_")
        bpy.ops.render.render(animation=True)
        rec["deform_job"] = dict(state.RENDER_JOB.last)
        rec["deform_objects"] = sum(1 for o in s.objects if o.type == "MESH")
        s.shadow_toolkit.save_render = True
        for frame in (1, 3):
            s.frame_set(frame)
            s.shadow_toolkit.render_path = os.path.join(out_dir, f"deform_reference_{frame}.png")
            bpy.ops.shadowtk.render_image()
        s.shadow_toolkit.save_render = False

    @check("render_region")
    def _():
        s = demo()
        s.render.film_transparent = False
        s.render.use_border = False
        s.render.filepath = os.path.join(out_dir, "region_full.png")
        bpy.ops.render.render(write_still=True)
        s.render.use_border = True
        s.render.border_min_x, s.render.border_max_x = 0.1, 0.55
        s.render.border_min_y, s.render.border_max_y = 0.2, 0.9
        for crop in (True, False):
            s.render.use_crop_to_border = crop
            s.render.filepath = os.path.join(out_dir, f"region_crop_{crop}.png")
            bpy.ops.render.render(write_still=True)
        s.render.use_border = False

    @check("render_error")
    def _():
        s = demo()
        s.camera = None
        for o in [o for o in s.objects if o.type == "CAMERA"]:
            bpy.data.objects.remove(o)
        s.render.filepath = os.path.join(out_dir, "no_camera.png")
        try:
            bpy.ops.render.render(write_still=True)
            rec["error_raised"] = None
        except RuntimeError as exc:
            rec["error_raised"] = str(exc)
        rec["error_file_written"] = os.path.exists(s.render.filepath)

    with open(os.path.join(out_dir, "record.json"), "w") as fh:
        json.dump(rec, fh, indent=1, default=str)


# -- the tests ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    from conftest import run_installed_child

    proc, out, rec = run_installed_child(__file__, "engine_output", tmp_path_factory)
    assert proc.returncode == 0 and rec is not None, proc.stdout[-4000:] + proc.stderr[-4000:]
    return rec, str(out)


def test_film_transparent_alpha_is_object_coverage(session):
    rec, out = session
    no_error(rec, "transparent")
    clear = png16(os.path.join(out, "engine_transparent_True.png"))
    opaque = png16(os.path.join(out, "engine_transparent_False.png"))
    workbench = png16(os.path.join(out, "workbench_transparent.png"))
    assert clear.shape == opaque.shape == workbench.shape == (H, W, 4)
    assert set(np.unique(clear[..., 3])) <= {0, 255}
    covered = clear[..., 3] == 255
    truth = workbench[..., 3] > 127
    assert 0.02 < truth.mean() < 0.9  # the object and some background are in view
    assert np.mean(covered != truth) < 0.005  # the same coverage but for a few edge pixels
    assert (opaque[..., 3] == 255).all()  # Film > Transparent off: opaque everywhere
    assert np.abs(clear - opaque)[covered][:, :3].max() <= 1  # the surfaces themselves are unchanged


def test_animation_of_a_static_scene_reads_and_uploads_its_meshes_once(session):
    rec, _ = session
    no_error(rec, "static_animation")
    assert rec["static_triangles"] >= 100_000
    assert rec["static_files"] == [f"static_{i:04d}.png" for i in range(1, 11)]
    job = rec["static_job"]
    assert job["frames"] == 10
    assert job.get("renderers_made", 0) <= 1  # the renderer of the renders before is kept
    assert job["mesh_reads"] == 2  # the sphere and the plane, on the first frame only
    assert job["gbuffer_batch_built"] == 2
    assert job["targets_built"] == 1
    assert rec["job_kept_after_animation"]  # for the next F12 (freed on file load, disable, exit)


def test_animation_of_a_deforming_object_rereads_it_and_renders_each_frame_right(session):
    rec, out = session
    no_error(rec, "deforming_animation")
    job = rec["deform_job"]
    assert job["frames"] == 3 and job.get("renderers_made", 0) <= 1
    # the deforming dodecahedron is read every frame, every other mesh once
    assert job["mesh_reads"] == rec["deform_objects"] + 2
    first, last = (png16(os.path.join(out, f"deform_{f:04d}.png")) for f in (1, 3))
    assert np.abs(first - last).max() > 50  # the shape changed
    for frame, image in ((1, first), (3, last)):
        ref = png16(os.path.join(out, f"deform_reference_{frame}.png"))
        assert np.abs(image - ref)[..., :3].max() <= 2, frame


def test_render_region_has_the_full_renders_pixels(session):
    """Render Region, cropped or not: the region's pixels are those of the full render (<= 1/255);
    uncropped, the image keeps the full size with nothing outside the region."""
    rec, out = session
    no_error(rec, "render_region")
    full = png16(os.path.join(out, "region_full.png"))
    h, w = full.shape[:2]
    x0, x1, y0, y1 = int(0.1 * w), int(0.55 * w), int(0.2 * h), int(0.9 * h)  # bottom-left origin
    want = full[h - y1 : h - y0, x0:x1]
    crop = png16(os.path.join(out, "region_crop_True.png"))
    assert crop.shape == want.shape
    assert np.abs(crop[..., :3] - want[..., :3]).max() <= 1
    assert want[..., :3].std() > 5  # the region shows something (shadows, floor), not a flat colour
    whole = png16(os.path.join(out, "region_crop_False.png"))
    assert whole.shape == full.shape
    assert np.abs(whole[h - y1 : h - y0, x0:x1, :3] - want[..., :3]).max() <= 1
    outside = np.ones(full.shape[:2], bool)
    outside[h - y1 : h - y0, x0:x1] = False
    assert whole[outside][:, 3].max() == 0  # Blender leaves the rest of an uncropped region empty


def test_a_failed_render_raises_and_saves_nothing(session):
    rec, _ = session
    no_error(rec, "render_error")
    assert rec["error_raised"] and "camera" in rec["error_raised"].lower()
    assert rec["error_file_written"] is False


def test_combined_pixels_alpha():
    """The engine's conversion on a known pattern (no Blender needed beyond the import)."""
    pytest.importorskip("bpy")
    from shadow_addon.blender.engine import combined_pixels

    color = np.zeros((2, 3, 4), np.float32)
    color[0, 0] = (0.5, 0.25, 1.0, 1.0)  # a surface at the top left
    color[1, 2] = (0.1, 0.2, 0.3, 0.0)  # background colour at the bottom right
    clear = combined_pixels(color.copy(), transparent=True).reshape(2, 3, 4)
    opaque = combined_pixels(color.copy(), transparent=False).reshape(2, 3, 4)
    assert clear[1, 0].tolist() == [0.5, 0.25, 1.0, 1.0]  # row 0 at the bottom
    assert clear[0, 2].tolist() == [0.0, 0.0, 0.0, 0.0]  # premultiplied background
    assert (opaque[..., 3] == 1.0).all()
    assert np.allclose(opaque[0, 2, :3], (0.1, 0.2, 0.3))


if __name__ == "__main__" and len(sys.argv) == 4 and sys.argv[1] == "--child":
    _child(*sys.argv[2:4])
