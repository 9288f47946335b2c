"""Render passes: the G-buffer, the techniques, the composite.

A *technique* is one module (``shadow_map``, ``shadow_volume``, ``ssao``) holding a
:class:`Technique` subclass registered with :func:`register`.  It reads the frame's
G-buffer and scene resources and returns screen-space results: a ``visibility`` texture
array (one layer per light, 1 = lit) for shadow techniques, an ``ao`` texture for AO
techniques.  The composite shades with whatever it gets.  A frame runs at most one
shadow technique and one AO technique; ``"ssao+shadow-map"`` names such a combination.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class TechniqueResult:
    visibility: object = None  # GPUTexture array (W, H, layers = lights), R16F/R32F, 1 = lit
    ao: object = None  # GPUTexture 2D, R16F/R32F, 1 = unoccluded (any resolution; sampled with uv)
    arrays: dict = field(default_factory=dict)  # extra numpy passes for the NPZ, (H, W) or (L, H, W)
    images: dict = field(default_factory=dict)  # extra pictures, name -> (H, W, 3) linear RGB (e.g. debug views)
    info: dict = field(default_factory=dict)  # sidecar figures: "gpu_bytes" (textures + buffers held), "warnings", ...


class Technique:
    """Base class of a technique: settings handling and the per-frame ``run``."""

    name = "base"
    kind = "shadow"  # "shadow" or "ao"
    defaults: dict = {}

    def __init__(self, renderer):
        self.renderer = renderer

    @classmethod
    def add_arguments(cls, parser) -> None:
        """Add this technique's command-line options (``--sm-*``, ``--sv-*``, ``--ao-*``)."""

    cli_names: dict = {}
    """argparse destination -> setting name, e.g. ``{"sm_size": "size"}``; flags default to None."""

    @classmethod
    def settings_from_args(cls, args) -> dict:
        """The settings the command line asked for (only those given; defaults fill the rest)."""
        given = {key: getattr(args, dest, None) for dest, key in cls.cli_names.items()}
        return {key: value for key, value in given.items() if value is not None}

    @classmethod
    def resolve(cls, settings: dict | None) -> dict:
        """Defaults overlaid with ``settings``; unknown keys are an error."""
        settings = dict(settings or {})
        unknown = set(settings) - set(cls.defaults)
        if unknown:
            raise ValueError(f"{cls.name}: unknown settings {', '.join(sorted(unknown))}")
        merged = dict(cls.defaults)
        merged.update(settings)
        return cls.validate(merged)

    @classmethod
    def validate(cls, settings: dict) -> dict:
        return settings

    def run(self, ctx, settings: dict) -> TechniqueResult:  # pragma: no cover - abstract
        raise NotImplementedError

    def free(self) -> None:
        """Release GPU resources this technique holds."""
