"""The shadow-map settings, declared once (plain data: no Blender, no GPU).

Each :class:`~shadow_addon.core.settings.Setting` row is the setting's default, range, flag, help
and trade-off; a row that reaches a shader also says how (``glsl``: its push-constant type,
``uniform``: its GLSL name where that differs, ``define``: the define that carries a choice), and
:mod:`.iface` builds the shaders' interfaces from these rows.
"""

from __future__ import annotations

from ...core.settings import Setting

FILTERS = ("hard", "pcf", "poisson", "pcss")
FILTER_CODE = {name: i for i, name in enumerate(FILTERS)}
MIN_SIZE, MAX_SIZE = 512, 8192
MAX_KERNEL = 15
PCSS_MAX_RADIUS = 64
"""Texels a PCSS search or filter may reach (the shader gets it as a define of the same name).

64 lets a 2048 map draw the penumbra of a light of 0.3 bounding radii (16, the earlier reach,
cut penumbrae to a quarter to a half of their width: penumbra MAE 0.13-0.19 against 0.05-0.09)."""
FILTER_MAX_REACH = 16
"""Texels the PCF and Poisson filters may reach (their largest kernel, 15, reaches 8.5)."""


def margin_texels(filter_name: str) -> int:
    """Padding of every slot window (texels): the filter's reach plus the bilinear footprint.

    PCSS reaches ``PCSS_MAX_RADIUS`` texels (wide penumbrae of large lights need it); the other
    filters share one smaller margin, so switching between them or changing the kernel re-runs
    only the visibility pass."""
    return (PCSS_MAX_RADIUS if filter_name == "pcss" else FILTER_MAX_REACH) + 2


SETTINGS = (
    Setting(
        "size",
        2048,
        "shadow map resolution",
        min=MIN_SIZE,
        max=MAX_SIZE,
        flag="--sm-size",
        unit="texels",
        trades="Larger maps: finer shadow edges, more memory and depth-pass time",
    ),
    Setting(
        "filter",
        "pcf",
        "shadow map filter",
        choices=FILTERS,
        flag="--sm-filter",
        trades="Wider filters: softer, less aliased edges at more texture taps per pixel",
        define="FILTER",
        blender_default="pcss",  # Blender scenes: penumbrae from each light's size, as EEVEE and Cycles
    ),
    Setting(
        "pcf_below",
        0.5,
        "pcss: a light whose penumbra is under this many pixels wide on screen (a bound from its size, the "
        "scene's box and the pixel size at its nearest point: lightshape.penumbra_pixels) is filtered with PCF "
        "kernel x kernel, no blocker search (0: every light PCSS)",
        min=0.0,
        max=8.0,
        unit="pixels",
        flag="--sm-pcf-below",
        trades="Larger: more lights take PCF (a sixth of PCSS's time on llvmpipe), their thin penumbrae drawn "
        "at the kernel's width",
    ),
    Setting(
        "kernel",
        5,
        "filter width in texels: PCF N x N, Poisson disc diameter",
        min=1,
        max=MAX_KERNEL,
        flag="--sm-kernel",
        trades="Bigger kernel: smoother penumbra, cost grows with its square",
        glsl="INT",
    ),
    Setting(
        "bias_constant",
        0.5,
        "constant depth bias",
        min=0.0,
        max=100.0,
        unit="texels",
        flag="--sm-bias-constant",
        trades="More bias: less shadow acne, but shadows detach from contacts (peter-panning)",
        glsl="FLOAT",
    ),
    Setting(
        "bias_slope",
        0.5,
        "slope-scaled depth bias, per unit of the surface's slope (tangent)",
        min=0.0,
        max=100.0,
        unit="texels",
        flag="--sm-bias-slope",
        trades="More slope bias: less acne on grazing surfaces, more peter-panning there",
        glsl="FLOAT",
    ),
    Setting(
        "normal_offset",
        1.0,
        "lookup offset along the normal",
        min=0.0,
        max=100.0,
        unit="texels",
        flag="--sm-normal-offset",
        trades="More offset: less acne, thin shadows shrink",
        glsl="FLOAT",
    ),
    Setting(
        "cull_front",
        False,
        "cull front faces of closed meshes in the depth pass",
        flag="--sm-cull-front",
        trades="Closed meshes: removes acne on lit faces; wrong on open meshes",
    ),
    Setting(
        "reuse_depth",
        True,
        "keep the lights' depth maps while nothing that casts shadows moved",
        trades="Faster redraws, the same image (benchmarks turn it off to time the depth pass)",
    ),
    Setting(
        "depth_culling",
        True,
        "depth pass: skip triangle chunks outside a slot's frustum, cull faces turned away from the light "
        "where the maps stay the same",
        trades="On: less depth-pass time (about half on meshes whose back faces it culls: closed ones, or "
        "holes facing away from the light), the same maps; off: every face of every caster in every slot",
    ),
    Setting(
        "one_pass",
        True,
        "evaluate every light in one full-screen pass (up to 6 per draw), PCF by textureGather",
        trades="Off: the original draw per light with per-texel taps; the same shadows within rounding, "
        "several times the visibility-pass time",
    ),
    Setting(
        "scissor",
        True,
        "one-pass visibility: only the pixels where the lights' shadows can fall (the casters' shadow "
        "within the scene's box, on screen); the rest reads lit",
        trades="The same shadows; off: every pixel runs the lookup (the composite ignores the extra work)",
    ),
    Setting(
        "resolution",
        "screen",
        "map resolution: 'screen' (fine enough for the view: about 2 texels per pixel of the casters on "
        "screen, at most size) or 'fixed' (size)",
        choices=("screen", "fixed"),
        flag="--sm-resolution",
        trades="screen: smaller maps where the casters are small on screen (less depth-pass time; a 1024 "
        "map doubles the tiny mismatch of a 2048 one); fixed: every map is size texels",
    ),
    Setting(
        "cascades",
        4,
        "sun cascades: splits of the view's depth range, each with its own map fitted to what it sees "
        "(only where the shadowed depth range's far / near exceeds 8: one mesh on its floor keeps one map)",
        min=1,
        max=4,
        flag="--sm-cascades",
        trades="More cascades: finer sun shadows near the camera over large scenes, one more map each to "
        "draw and keep; 1: one map over every caster",
    ),
    Setting(
        "cascade_lambda",
        0.75,
        "sun cascades' split: the practical scheme's mix of logarithmic (1) and uniform (0) splits",
        min=0.0,
        max=1.0,
        flag="--sm-cascade-lambda",
        trades="Nearer 1: finer texels close to the camera, coarser far away; nearer 0: the reverse",
    ),
    Setting(
        "cascade_blend",
        0.1,
        "sun cascades: share of a cascade's depth range over which it blends into the next",
        min=0.0,
        max=0.5,
        flag="--sm-cascade-blend",
        trades="Wider: no visible seam between cascades, two lookups per pixel in the band",
    ),
    Setting(
        "light_samples",
        6,
        "maps per light large for its distance (size >= 0.2 of its distance to the casters: area lights "
        "close by), each from a point of its shape, weighed per pixel by that point's share of the light",
        min=1,
        max=6,
        flag="--sm-light-samples",
        trades="More: penumbrae of large lights closer to Cycles', one more depth map and lookup each; 1: one "
        "map from the light's centre (PCSS alone)",
    ),
    Setting(
        "light_sizes",
        None,
        "map resolution per light (empty entries take size)",
        kind="int_list",
        min=MIN_SIZE,
        max=MAX_SIZE,
        trades="Smaller maps for minor lights: less depth-pass time",
    ),
)
"""``size`` is the map resolution of every light; ``light_sizes`` (a list, one entry per light,
``None`` entries take ``size``) overrides it per light: the array is as large as the largest,
a smaller light draws into the centred square of its layer.  ``reuse_depth`` skips the depth
passes when nothing they depend on changed (benchmarks turn it off to time them)."""
