"""What one shadow-volume frame's steps share: :class:`VolumeFrame`.

``ShadowVolume.run`` (:mod:`.technique`) is a sequence of named steps (set up, plan a light's
silhouettes, count its volumes, resolve, read back for debugging, report); they pass one
:class:`VolumeFrame` instead of sharing closures.  It holds the frame's inputs, what the set-up
derived from them once (casters, shaders, matrices, clip planes) and the figures the steps add up
for the sidecar (:class:`LightFigures`).  Plain data: it imports nothing of Blender.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np


@dataclass
class LightFigures:
    """The sidecar's per-light figures, summed over a light's samples and casters."""

    quads: list[int]
    """Volume quads drawn (silhouette: records with m != 0; all-edges: every record instanced)."""
    caps: list[int]
    """Cap triangles drawn."""
    counting: list[set]
    """The countings used ("z-pass", "z-fail")."""
    draws: list[int]
    """Draw calls of the counting passes."""
    samples: list[int] = field(default_factory=list)
    """Points each light was sampled with (1: hard; see lightshape.soft_sample_count)."""
    modes: set = field(default_factory=set)
    """Caster modes used over all lights ("front", "both")."""
    cpu_seconds: float = 0.0
    """Time spent planning silhouettes in numpy."""

    @classmethod
    def for_lights(cls, n: int) -> LightFigures:
        return cls([0] * n, [0] * n, [set() for _ in range(n)], [0] * n, [1] * n)

    def counting_labels(self) -> list[str]:
        """Per light: "z-pass", "z-fail", "mixed" (some objects each) or "none"."""
        return [next(iter(c)) if len(c) == 1 else ("mixed" if c else "none") for c in self.counting]


@dataclass
class VolumeFrame:
    """One frame of shadow volumes: inputs, set-up and running figures (see the module docstring)."""

    scene: object
    view: object
    gbuf: object
    """The frame's G-buffer (``position`` texture, ``width``, ``height``)."""
    settings: dict
    """The technique's resolved settings."""
    casters: list
    """:class:`.planning.Caster` of every mesh object that casts."""
    flat: list[str]
    """Names of objects whose matrix is singular or not finite: they cast nothing (a warning)."""
    shader: object
    """The volume shader of the method (silhouette or all-edges)."""
    can_clip: bool
    """The silhouette shader writes gl_ClipDistance (z-pass volumes are clipped to the receivers' box)."""
    signer: object
    """all-edges: the face-sign shader; None for silhouette."""
    resolve: object
    """The count -> visibility full-screen shader."""
    template: object
    """all-edges: (edge quad, caps) template batches; None for silhouette."""
    vp: np.ndarray
    """World -> clip with the far plane at infinity (:func:`.planning.volume_projection`)."""
    depth_world: np.ndarray
    """Row: world point -> view depth."""
    bias: float
    """The z-fail test point's offset towards the camera, in scene units."""
    near_quad: np.ndarray | None
    """The near-plane rectangle when z-pass may be used (silhouette, ``counting=auto``, perspective)."""
    clip: np.ndarray | None
    """World clip planes of the receivers' box for z-pass volumes (None: no clipping)."""
    ubo: Callable
    """``(key, bytes) -> GPUUniformBuf``: the technique's uniform blocks, kept between frames."""
    figures: LightFigures
    instanced: object = None
    """silhouette: the instanced objects' volume shader (:func:`.shaders.instanced_shader`)."""
    cache: object = None
    """The technique's :class:`.planning.VolumeCache` (camera-free volumes kept between frames), or None."""
    batches_built: int = 0
    """GPU index batches made this frame (0 on a camera-only redraw that reuses every volume)."""
    reuse: dict = field(default_factory=dict)
    """The frame's ``volumes_planned``, ``volumes_reused`` and ``batches_built`` (the sidecar's)."""
    counts: list = field(default_factory=list)
    """debug: each light's count target read back, (H, W)."""
    layers: list = field(default_factory=list)
    """debug: each light's fog target read back, (H, W)."""

    @property
    def lights(self) -> list:
        return self.scene.lights

    @property
    def silhouette(self) -> bool:
        return self.settings["method"] == "silhouette"

    @property
    def size(self) -> tuple[int, int]:
        return (self.gbuf.width, self.gbuf.height)
