"""SSAO (issues 5 and 15): fidelity against the ray-traced oracle, blurs, half resolution,
interleaved sampling, caching, bad input.

Fidelity runs at 640x480 on three meshes (spot, fandisk, suzanne: a closed scan, a CAD part
with flat walls, an open non-manifold mesh); the slow test repeats it on every mesh in
assets/.  The defaults (half resolution; interleaved in horizon mode) must correlate with the
oracle at DEFAULT_CORRELATION or better on every mesh.  The oracle is evaluated on a seeded
subset of surface pixels plus pixels within 3 pixels of depth discontinuities (where the
blurs differ), with 256 cosine-weighted rays each, at the same radius as the SSAO pass.
"""

from __future__ import annotations

import argparse

import numpy as np
import pytest
from conftest import load_scene

from shadow_addon.reference.bench import TEST_MESHES as ALL_MESHES  # every test mesh of assets/
from shadow_addon.reference.metrics import continuous_metrics, dilate

W, H = 640, 480
RADIUS = 0.5
ORACLE_RAYS = 256
SURFACE_PIXELS = 2000
BAND_PIXELS = 1500
BAND = 3
DEFAULT_CORRELATION = 0.85  # issue 15: what the fast defaults keep on every test mesh
FAST_MESHES = ("spot.obj", "fandisk.obj", "suzanne.obj")


def ssao_settings(**kw) -> dict:
    s = {"radius": RADIUS}
    s.update(kw)
    return {"ssao": s}


def view_depth(pos: np.ndarray, view) -> np.ndarray:
    """Distance in front of the camera of each pixel's surface point, +inf on the background."""
    m = view.view_matrix
    z = -(np.nan_to_num(pos) @ m[2, :3] + m[2, 3])
    return np.where(np.all(np.isfinite(pos), axis=-1), z, np.inf)


def silhouette_band(pos: np.ndarray, view, band: int = BAND, jump: float = 0.05) -> np.ndarray:
    """Surface pixels within ``band`` pixels of a depth discontinuity.

    A discontinuity lies between 4-neighbours whose view depths differ by more than
    ``jump`` of the nearer one (background counts as infinitely far).
    """
    z = view_depth(pos, view)
    edge = np.zeros(z.shape, bool)
    for axis in (0, 1):
        a = np.swapaxes(z, 0, axis)
        e = np.swapaxes(edge, 0, axis)
        with np.errstate(invalid="ignore"):
            disc = ~(np.abs(a[1:] - a[:-1]) <= jump * np.minimum(a[1:], a[:-1]))
        e[1:] |= disc
        e[:-1] |= disc
    return dilate(edge, band) & np.isfinite(z)


class Case:
    """One mesh's scene, view, G-buffer passes and oracle AO on a pixel subset."""

    def __init__(self, renderer, name: str):
        from shadow_addon.reference.oracle import Oracle

        self.name = name
        self.scene = load_scene(name)
        self.view = self.scene.camera.view(W, H)
        frame = renderer.render(self.scene, self.view, "ssao", settings=ssao_settings(), passes=True)
        self.position, self.normal = frame.passes["position"], frame.passes["normal"]
        self.surface = np.all(np.isfinite(self.position), axis=-1)
        self.band = silhouette_band(self.position, self.view)
        rng = np.random.default_rng(5)
        rows, cols = np.nonzero(self.surface)
        pick = rng.choice(len(rows), min(SURFACE_PIXELS, len(rows)), replace=False)
        brows, bcols = np.nonzero(self.band)
        bpick = rng.choice(len(brows), min(BAND_PIXELS, len(brows)), replace=False)
        self.sample = np.zeros(self.surface.shape, bool)
        self.sample[rows[pick], cols[pick]] = True  # an unbiased subset of the surface
        pixels = np.concatenate([np.stack([rows[pick], cols[pick]], 1), np.stack([brows[bpick], bcols[bpick]], 1)])
        self.ref = Oracle(self.scene).ambient_occlusion(
            self.position, self.normal, radius=RADIUS, rays=ORACLE_RAYS, pixels=pixels, seed=3
        )

    def frame(self, renderer, **kw):
        return renderer.render(self.scene, self.view, "ssao", settings=ssao_settings(**kw), passes=True)

    def metrics(self, ao: np.ndarray, where: str = "surface") -> dict:
        mask = self.sample if where == "surface" else self.band
        return continuous_metrics(ao, self.ref, mask)


_CASES: dict[str, Case] = {}


def case(renderer, name: str) -> Case:
    if name not in _CASES:
        _CASES[name] = Case(renderer, name)
    return _CASES[name]


# -- kernel, noise, settings --------------------------------------------------------------------------


def test_kernel_is_seeded_hemisphere_with_quadratic_scaling(gpu_ready):
    from shadow_addon.passes.ssao import hemisphere_kernel

    k = hemisphere_kernel(64, seed=0)
    assert k.shape == (64, 3) and k.dtype == np.float32
    assert np.array_equal(k, hemisphere_kernel(64, seed=0))  # reproducible
    assert not np.allclose(k, hemisphere_kernel(64, seed=1))
    assert np.all(k[:, 2] >= 0.0)  # +Z hemisphere
    lengths = np.linalg.norm(k, axis=1)
    t = np.arange(64) / 64
    assert np.allclose(lengths, 0.1 + 0.9 * t * t, atol=1e-6)
    assert (lengths < 0.5).sum() > 40  # quadratic: most samples near the origin


def test_noise_is_tiled_rotation_and_stratified(gpu_ready):
    from shadow_addon.passes.ssao import rotation_noise

    n = rotation_noise(4, seed=0)
    assert n.shape == (4, 4, 4)
    assert np.array_equal(n, rotation_noise(4, seed=0))
    assert np.all(np.abs(n[..., :2]) <= 1.0)
    strata = (np.arange(16) + 0.5) / 16
    for ch in (2, 3):
        assert np.allclose(np.sort(n[..., ch].ravel()), strata)


def test_horizon_layout_fits_the_sample_budget(gpu_ready):
    from shadow_addon.passes.ssao import KERNEL_LIMIT, horizon_layout

    assert horizon_layout(16) == (2, 4)
    assert horizon_layout(64) == (4, 8)
    for n in range(2, KERNEL_LIMIT + 1):
        slices, steps = horizon_layout(n)
        assert slices >= 1 and steps >= 1 and 2 * slices * steps <= n


@pytest.mark.parametrize(
    "bad, words",
    [
        ({"samples": 0}, "from 1 to 256"),
        ({"samples": 257}, "from 1 to 256"),
        ({"samples": 2.5}, "integer"),
        ({"radius": 0.0}, "radius"),
        ({"radius": -1.0}, "radius"),
        ({"radius": float("nan")}, "radius"),
        ({"bias": -0.1}, "bias"),
        ({"bias": 0.6}, "bias"),
        ({"noise": 0}, "noise"),
        ({"mode": "ray"}, "mode"),
        ({"blur": "gauss"}, "blur"),
        ({"mode": "horizon", "samples": 1}, "horizon"),
        ({"half_res": "no"}, "half_res"),
        ({"interleave": True}, "interleave"),
        ({"blur": "separable"}, "blur"),
        ({"kernel": 3}, "unknown"),
    ],
)
def test_bad_settings_raise_clear_value_error(gpu_ready, bad, words):
    from shadow_addon.render.registry import REGISTRY

    cls = REGISTRY["ssao"]
    with pytest.raises(ValueError) as exc:
        cls.resolve(bad)
    msg = str(exc.value)
    assert "ssao" in msg and words in msg and "\n" not in msg


def test_bad_settings_are_refused_by_the_renderer(renderer):
    scene = load_scene("dodecahedron.obj")
    with pytest.raises(ValueError, match="from 1 to 256"):
        renderer.render(scene, scene.camera.view(32, 24), "ssao", settings={"ssao": {"samples": 0}})


def test_cli_flags_map_to_settings(gpu_ready):
    from shadow_addon.render.registry import REGISTRY

    cls = REGISTRY["ssao"]
    parser = argparse.ArgumentParser()
    cls.add_arguments(parser)
    assert cls.settings_from_args(parser.parse_args([])) == {}
    args = parser.parse_args(
        "--ao-mode horizon --ao-samples 32 --ao-radius 0.3 --ao-bias 0.01 --ao-noise 8 --ao-blur box"
        " --ao-full-res --ao-interleave on".split()
    )
    got = cls.settings_from_args(args)
    assert got == {
        "mode": "horizon",
        "samples": 32,
        "radius": 0.3,
        "bias": 0.01,
        "noise": 8,
        "blur": "box",
        "half_res": False,
        "interleave": "on",
    }
    assert cls.resolve(got)["samples"] == 32
    assert cls.resolve({})["half_res"] is True and cls.resolve({})["interleave"] == "auto"  # the fast defaults


# -- shader behaviour on known images ------------------------------------------------------------------


def test_passes_and_box_blur_average_one_noise_tile(renderer):
    """``ao`` with blur none equals ``ao_raw``; the box blur, two 1-D passes, is the 2-D 4x4 tile
    mean of ``ao_raw`` on every surface pixel, silhouettes included (full resolution)."""
    c = load_scene("spot.obj")
    view = c.camera.view(160, 120)
    f_none = renderer.render(c, view, "ssao", settings=ssao_settings(blur="none", half_res=False), passes=True)
    raw = f_none.passes["ao_raw"]
    assert raw.shape == (120, 160) and f_none.passes["ao"].shape == (120, 160)
    assert np.allclose(f_none.passes["ao"], raw)
    assert raw.min() < 0.7  # there is occlusion to blur
    f_box = renderer.render(c, view, "ssao", settings=ssao_settings(blur="box", half_res=False), passes=True)
    assert np.array_equal(f_box.passes["ao_raw"], raw)
    # GL offsets -2..1 in x and y; image rows run top-down, so GL dy = -2..1 is rows +2..-1
    pad = np.pad(raw, 2, mode="edge")
    box = np.zeros_like(raw)
    for dy in range(-2, 2):
        for dx in range(-2, 2):
            box += pad[2 - dy : 2 - dy + 120, 2 + dx : 2 + dx + 160]
    box /= 16
    surface = np.all(np.isfinite(f_box.passes["position"]), axis=-1)
    inner = np.zeros_like(surface)
    inner[3:-3, 3:-3] = True
    k = surface & inner
    assert np.abs(f_box.passes["ao"][k] - box[k]).max() < 4e-3  # R16F storage


def _flat_floor_inside(frame, margin: int = 4) -> np.ndarray:
    """Pixels of the (planar, +Z) floor at least ``margin`` pixels from anything else."""
    pos, nor = frame.passes["position"], frame.passes["normal"]
    surface = np.all(np.isfinite(pos), axis=-1)
    z = np.nan_to_num(pos[..., 2], nan=np.inf)
    floor = surface & (np.nan_to_num(nor[..., 2]) > 0.999) & (np.abs(z - z.min()) < 1e-4)
    return floor & ~dilate(~floor, margin)


@pytest.mark.parametrize("half", [False, True])
def test_separable_bilateral_blur_equals_the_2d_one_on_one_surface(renderer, half):
    """Two 1-D passes give the 2-D bilateral window's result where every tap lies on one plane
    with one normal (the floor, away from the mesh): all weights are 1 there in both."""
    scene = load_scene("spot.obj")
    view = scene.camera.view(160, 120)
    sep = renderer.render(scene, view, "ssao", settings=ssao_settings(blur="bilateral", half_res=half), passes=True)
    two = renderer.render(scene, view, "ssao", settings=ssao_settings(blur="bilateral-2d", half_res=half), passes=True)
    inside = _flat_floor_inside(sep)
    assert inside.sum() > 5000 and sep.passes["ao"][inside].min() < 0.9  # a floor with occlusion on it
    assert np.abs(sep.passes["ao"][inside] - two.passes["ao"][inside]).max() < 2e-3  # R16F storage
    surface = np.all(np.isfinite(sep.passes["position"]), axis=-1)
    assert np.abs(sep.passes["ao"] - two.passes["ao"])[surface].mean() < 2e-3  # near edges: close


@pytest.mark.parametrize("mode", ["hemisphere", "horizon"])
def test_interleaved_sampling_gives_each_pixel_a_quarter_of_the_block(renderer, mode):
    """Interleaved: 16 of the 64 samples per pixel, 64 per 2x2 block; the blur recombines them
    into nearly the image of 64 samples per pixel."""
    scene = load_scene("spot.obj")
    view = scene.camera.view(160, 120)
    frames = {}
    for inter in ("on", "off"):
        for blur in ("none", "bilateral"):
            kw = dict(mode=mode, interleave=inter, blur=blur, half_res=False)
            frames[inter, blur] = renderer.render(scene, view, "ssao", settings=ssao_settings(**kw), passes=True)
    info_on, info_off = frames["on", "none"].info["ssao"], frames["off", "none"].info["ssao"]
    assert info_on["interleave"] and not info_off["interleave"]
    assert (info_on["samples_per_pixel"], info_on["samples_per_block"]) == (16, 64)
    assert (info_off["samples_per_pixel"], info_off["samples_per_block"]) == (64, 64)
    surface = np.all(np.isfinite(frames["on", "none"].passes["position"]), axis=-1)
    raw_on, raw_off = frames["on", "none"].passes["ao_raw"], frames["off", "none"].passes["ao_raw"]
    if mode == "hemisphere":  # 16 samples: AO in steps of 1/16 (64 would give finer ones)
        assert np.abs(raw_on * 16 - np.round(raw_on * 16)).max() < 1e-3
        assert np.abs(raw_off * 16 - np.round(raw_off * 16)).max() > 0.2
    blurred = np.abs(frames["on", "bilateral"].passes["ao"] - frames["off", "bilateral"].passes["ao"])[surface]
    assert blurred.mean() < 0.4 * np.abs(raw_on - raw_off)[surface].mean() and blurred.mean() < 0.01
    # auto: interleaved in horizon mode only
    auto = renderer.render(scene, view, "ssao", settings=ssao_settings(mode=mode), passes=False)
    assert auto.info["ssao"]["interleave"] == (mode == "horizon")


def test_half_resolution_upsampling_ignores_taps_across_silhouettes(renderer):
    """Each full-resolution pixel mixes its four AO texels by their surfaces: where a pixel's taps
    straddle a depth discontinuity (or the background), its AO stays within the range of the taps
    on its own surface, which plain bilinear filtering leaves on many of them."""
    scene = load_scene("spot.obj")
    w, h = 320, 240
    view = scene.camera.view(w, h)
    f = renderer.render(scene, view, "ssao", settings=ssao_settings(blur="none"), passes=True)
    assert f.info["ssao"]["ao_resolution"] == [w // 2, h // 2]
    z = view_depth(f.passes["position"], view)[::-1]  # rows bottom-up from here: GL rows
    ao, raw_full = f.passes["ao"][::-1], f.passes["ao_raw"][::-1]
    low, low_z = raw_full[::2, ::2], z[::2, ::2]  # AO texel t stands for G-buffer texel 2t
    ys, xs = np.mgrid[0:h, 0:w]
    taps, tap_z, weights = [], [], []
    for j in (0, 1):
        for i in (0, 1):
            ty, tx = np.minimum(ys // 2 + j, h // 2 - 1), np.minimum(xs // 2 + i, w // 2 - 1)
            taps.append(low[ty, tx])
            tap_z.append(low_z[ty, tx])
            weights.append(((xs % 2) / 2 if i else 1 - (xs % 2) / 2) * ((ys % 2) / 2 if j else 1 - (ys % 2) / 2))
    taps, tap_z, weights = np.stack(taps), np.stack(tap_z), np.stack(weights)
    live = weights > 0
    with np.errstate(invalid="ignore"):
        gap = np.abs(tap_z - z) / z
    same, across = live & (gap < 0.02), live & ~(gap < 0.2)  # across: another surface or the background
    mixed = np.isfinite(z) & same.any(0) & across.any(0) & ~(live & ~same & ~across).any(0)
    assert mixed.sum() > 200
    hi = np.where(same, taps, -np.inf).max(0)[mixed]
    lo = np.where(same, taps, np.inf).min(0)[mixed]
    assert np.all(ao[mixed] <= hi + 2e-3) and np.all(ao[mixed] >= lo - 2e-3)
    plain = (weights * taps).sum(0)[mixed]
    assert ((plain > hi + 0.03) | (plain < lo - 0.03)).sum() > 20  # the test is not vacuous


def test_flat_floor_is_open_in_both_modes(renderer):
    """No self-occlusion on a plane: looking down at empty floor AO stays at 1."""
    from shadow_addon.core.scene import camera_from_placement

    scene = load_scene("spot.obj")
    scene.camera = camera_from_placement(scene.center, 1.0, pos=(3.5, 3.5, 2.5), target=(3.5, 2.0, 0.0))
    view = scene.camera.view(160, 120)
    for mode, samples in (("hemisphere", 64), ("horizon", 16), ("horizon", 64)):
        f = renderer.render(scene, view, "ssao", settings=ssao_settings(mode=mode, samples=samples), passes=True)
        surface = np.all(np.isfinite(f.passes["position"]), axis=-1)
        assert surface.mean() > 0.5
        ao = f.passes["ao"][surface]
        assert ao.min() > 0.97 and ao.mean() > 0.995, (mode, samples, ao.min(), ao.mean())


@pytest.mark.parametrize("half, darkest", [(False, 0.6), (True, 0.7)])
def test_composite_multiplies_ao_into_the_lighting(renderer, half, darkest):
    """At full resolution as before; at half (the default) the same product, with a little less
    contrast in Suzanne's deepest creases at this small size (80x60 AO pixels)."""
    scene = load_scene("suzanne.obj")
    view = scene.camera.view(160, 120)
    bare = renderer.render(scene, view, "none", passes=True)
    f = renderer.render(scene, view, "ssao", settings=ssao_settings(half_res=half), passes=True)
    lum_bare, lum = bare.color[..., :3].sum(-1), f.color[..., :3].sum(-1)
    k = lum_bare > 0.05
    ratio = lum[k] / lum_bare[k]
    assert np.abs(ratio - f.passes["ao"][k]).max() < 0.01
    assert f.passes["ao"][k].min() < darkest


@pytest.mark.lts
def test_combines_with_a_shadow_technique(renderer):
    from shadow_addon.render.registry import REGISTRY

    shadows = sorted(n for n, c in REGISTRY.items() if c.kind == "shadow")
    if not shadows:
        pytest.skip("no shadow technique registered yet")
    scene = load_scene("spot.obj")
    view = scene.camera.view(96, 72)
    f = renderer.render(scene, view, f"ssao+{shadows[0]}", passes=True)
    assert "ao" in f.passes and "visibility" in f.passes
    assert np.isfinite(f.color).all()


# -- bad scenes ------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["hemisphere", "horizon"])
def test_nothing_on_screen_gives_open_ao(renderer, mode):
    from shadow_addon.core.scene import camera_from_placement

    scene = load_scene("spot.obj")
    scene.camera = camera_from_placement(scene.center, 1.0, pos=(0.0, 0.0, 3.0), target=(0.0, 0.5, 10.0))
    f = renderer.render(scene, scene.camera.view(64, 48), "ssao", settings=ssao_settings(mode=mode), passes=True)
    assert not np.isfinite(f.passes["position"]).any()  # really nothing
    assert np.all(f.passes["ao"] == 1.0)
    assert np.isfinite(f.color).all()


@pytest.mark.parametrize("mode, half", [("hemisphere", False), ("horizon", False), ("horizon", True)])
def test_camera_inside_the_mesh_is_finite(renderer, mode, half):
    """Inside a closed mesh: no NaN, AO in [0, 1] on every pixel.

    Screen space cannot see the enclosure behind and around the camera (the oracle gives
    about 0.5 here), so the AO reads mostly open: the known limit of any SSAO, written in
    docs/ssao.md.  What must hold is a valid image, and no invented occlusion.
    """
    from shadow_addon.core.scene import camera_from_placement
    from shadow_addon.reference.oracle import Oracle

    scene = load_scene("spot.obj")
    inside = scene.center + np.array([0.0, 0.0, 0.1])
    scene.camera = camera_from_placement(scene.center, 1.0, pos=inside, target=inside + np.array([1.0, 0.3, 0.0]))
    f = renderer.render(
        scene, scene.camera.view(48, 36), "ssao", settings=ssao_settings(mode=mode, half_res=half), passes=True
    )
    ao = f.passes["ao"]
    assert np.isfinite(f.color).all() and np.isfinite(ao).all() and np.isfinite(f.passes["ao_raw"]).all()
    assert ao.min() >= 0.0 and ao.max() <= 1.0
    surface = np.all(np.isfinite(f.passes["position"]), axis=-1)
    assert surface.all()  # the inside of the mesh fills the view
    ref = Oracle(scene).ambient_occlusion(f.passes["position"], f.passes["normal"], radius=RADIUS, rays=32)
    assert ao.mean() >= np.nanmean(ref)


@pytest.mark.parametrize(
    "kw",
    [
        {"radius": 1e-6, "bias": 0.0},
        {"radius": 1e3},
        {"samples": 1, "noise": 1},
        {"samples": 256, "noise": 64, "mode": "hemisphere"},
        {"samples": 2, "mode": "horizon", "noise": 1},
        {"samples": 256, "mode": "horizon", "half_res": True},
    ],
)
def test_extreme_settings_stay_finite(renderer, kw):
    scene = load_scene("teapot.obj")
    f = renderer.render(scene, scene.camera.view(33, 25), "ssao", settings=ssao_settings(**kw), passes=True)
    ao = f.passes["ao"]
    assert np.isfinite(f.color).all() and np.isfinite(ao).all()
    assert ao.min() >= 0.0 and ao.max() <= 1.0


def test_orthographic_camera(renderer):
    from shadow_addon.core.scene import CameraSpec
    from shadow_addon.core.view import look_at, orthographic

    scene = load_scene("spot.obj")
    scene.camera = CameraSpec(
        view_matrix=look_at((3.0, -3.0, 2.5), scene.center),
        proj_matrix=orthographic(-1.6, 1.6, -1.2, 1.2, 0.1, 20.0),
    )
    for mode in ("hemisphere", "horizon"):
        f = renderer.render(scene, scene.camera.view(128, 96), "ssao", settings=ssao_settings(mode=mode), passes=True)
        assert np.isfinite(f.color).all()
        ao = f.passes["ao"]
        assert ao.min() < 0.7 and np.median(ao) > 0.95, mode


# -- caching ---------------------------------------------------------------------------------------


def test_second_frame_rebuilds_nothing_and_settings_rebuild_only_their_part(gpu_ready):
    from shadow_addon.render.renderer import Renderer

    scene = load_scene("dodecahedron.obj")
    view = scene.camera.view(64, 48)
    with Renderer() as r:
        f = r.render(scene, view, "ssao", settings=ssao_settings())
        assert f.info["ssao"]["ao_resolution"] == [32, 24]  # half resolution by default
        tech = r.technique("ssao")
        first = dict(tech.builds)
        assert first == {"kernel": 1, "noise": 1, "targets": 1}
        r.render(scene, view, "ssao", settings=ssao_settings())
        r.render(
            scene,
            view,
            "ssao",
            settings=ssao_settings(radius=0.3, bias=0.01, blur="box", mode="horizon", interleave="on"),
        )
        assert dict(tech.builds) == first
        r.render(scene, view, "ssao", settings=ssao_settings(samples=32))
        assert dict(tech.builds) == {"kernel": 2, "noise": 1, "targets": 1}
        r.render(scene, view, "ssao", settings=ssao_settings(samples=32, noise=8))
        assert dict(tech.builds) == {"kernel": 2, "noise": 2, "targets": 1}
        f = r.render(scene, view, "ssao", settings=ssao_settings(samples=32, noise=8, half_res=False), passes=True)
        assert dict(tech.builds) == {"kernel": 2, "noise": 2, "targets": 2}
        assert f.info["ssao"]["ao_resolution"] == [64, 48]
        assert f.passes["ao"].shape == (48, 64) and f.passes["ao_raw"].shape == (48, 64)
    assert tech._targets is None and tech._kernel is None and tech._noise is None  # freed


# -- fidelity against the oracle --------------------------------------------------------------------------


def _fidelity(renderer, name: str) -> dict:
    c = case(renderer, name)
    out = {}
    for label, kw in {
        "default": {},
        "default_horizon": dict(mode="horizon"),
        "hemi64": dict(mode="hemisphere", samples=64, blur="bilateral"),
        "hemi64_box": dict(mode="hemisphere", samples=64, blur="box"),
        "hori16": dict(mode="horizon", samples=16, blur="bilateral"),
        "hori16_box": dict(mode="horizon", samples=16, blur="box"),
    }.items():
        f = c.frame(renderer, **kw)
        assert np.isfinite(f.color).all() and np.isfinite(f.passes["ao"]).all()
        out[label] = c.metrics(f.passes["ao"])
        out[label + "_band"] = c.metrics(f.passes["ao"], "band")
    return out


def _check_fidelity(m: dict, name: str) -> None:
    summary = {k: (round(v["mae"], 4), round(v["correlation"], 3)) for k, v in m.items()}
    # the fast defaults (half resolution; interleaved in horizon mode) keep issue 15's correlation
    assert m["default"]["correlation"] >= DEFAULT_CORRELATION, (name, summary)
    assert m["default_horizon"]["correlation"] >= DEFAULT_CORRELATION, (name, summary)
    # hemisphere at 64 samples correlates with the ray-traced AO
    assert m["hemi64"]["correlation"] >= 0.75, (name, summary)
    assert m["hemi64_box"]["correlation"] >= 0.75, (name, summary)
    # horizon mode at a quarter of the samples has the lower mean absolute error
    assert m["hori16"]["mae"] < m["hemi64"]["mae"], (name, summary)
    # the edge-aware blur beats the box blur near depth discontinuities (horizon mode, whose
    # own error there is small enough for the blur's bleeding to show)
    assert m["hori16_band"]["mae"] < m["hori16_box_band"]["mae"], (name, summary)
    assert m["hori16_band"]["pixels"] > 1000


@pytest.mark.lts
@pytest.mark.parametrize("name", FAST_MESHES)
def test_fidelity_against_ray_traced_ao(renderer, name):
    m = _fidelity(renderer, name)
    _check_fidelity(m, name)


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in ALL_MESHES if n not in FAST_MESHES])
def test_fidelity_on_every_mesh(renderer, name):
    m = _fidelity(renderer, name)
    _check_fidelity(m, name)


def test_half_resolution_costs_little_error(renderer):
    c = case(renderer, "spot.obj")
    for mode, samples in (("hemisphere", 64), ("horizon", 16)):
        full = c.frame(renderer, mode=mode, samples=samples, half_res=False)
        half = c.frame(renderer, mode=mode, samples=samples, half_res=True)
        assert half.info["ssao"]["ao_resolution"] == [W // 2, H // 2]
        assert "ssao_upsample" in half.timings and "ssao_upsample" not in full.timings
        assert half.passes["ao"].shape == (H, W)
        mf, mh = c.metrics(full.passes["ao"]), c.metrics(half.passes["ao"])
        assert mh["mae"] < mf["mae"] * 1.25 + 0.001, (mode, mf, mh)
        assert mh["correlation"] > mf["correlation"] - 0.05, (mode, mf, mh)
        # edge-aware upsampling: no wholesale bleeding across silhouettes either
        bf, bh = c.metrics(full.passes["ao"], "band"), c.metrics(half.passes["ao"], "band")
        assert bh["mae"] < bf["mae"] * 1.3 + 0.002, (mode, bf, bh)
