"""The technique base class and what a technique returns.

A *technique* is one module of :mod:`shadow_addon.passes` (``shadow_map``, ``shadow_volume``,
``ssao``) holding a :class:`Technique` subclass, listed in :mod:`shadow_addon.render.registry`.  It reads the frame's
G-buffer and scene resources and returns screen-space results: a ``visibility`` texture
array (one layer per light, 1 = lit) for shadow techniques, an ``ao`` texture for AO
techniques.  The composite shades with whatever it gets.  A frame runs at most one
shadow technique and one AO technique; ``"ssao+shadow-map"`` names such a combination.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..core import settings as settings_mod
from ..core.settings import Setting


@dataclass
class TechniqueResult:
    visibility: object = None  # GPUTexture array (W, H, layers = lights), R16F/R32F, 1 = lit
    ao: object = None  # GPUTexture 2D, R16F/R32F, 1 = unoccluded (any resolution; sampled with uv)
    arrays: dict = field(default_factory=dict)  # extra numpy passes for the NPZ, (H, W) or (L, H, W)
    images: dict = field(default_factory=dict)  # extra pictures, name -> (H, W, 3) linear RGB (e.g. debug views)
    info: dict = field(default_factory=dict)  # sidecar figures: "gpu_bytes" (textures + buffers held), "warnings", ...


class Technique:
    """Base class of a technique: declared settings and the per-frame ``run``.

    A subclass sets ``name``, ``kind``, ``label``, ``description`` and ``SETTINGS`` (a tuple of
    :class:`~shadow_addon.core.settings.Setting`); ``defaults``, ``cli_names``, the command-line
    options, validation and the add-on's properties are all generated from ``SETTINGS``.
    Rules that tie several settings together go in :meth:`check`.
    """

    name = "base"
    kind = "shadow"  # "shadow" or "ao"
    label = ""
    """What the add-on's technique menu and the reports call it ("Shadow Map"); default: the name, title-cased."""
    description = ""
    """One line on what it does and trades (the menu's tooltip); default: the first line of the class docstring."""
    cli_title = ""
    """Title of the technique's group in ``--help`` (default: its name)."""
    SETTINGS: tuple[Setting, ...] = ()
    defaults: dict = {}
    """key -> default, generated from ``SETTINGS``."""
    cli_names: dict = {}
    """argparse destination -> setting key, e.g. ``{"sm_size": "size"}``, generated from ``SETTINGS``."""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        keys = [s.key for s in cls.SETTINGS]
        if len(set(keys)) != len(keys):
            raise TypeError(f"{cls.__name__}: a setting key is declared twice")
        cls.defaults = settings_mod.defaults(cls.SETTINGS)
        if not cls.__dict__.get("label"):
            cls.label = cls.name.replace("-", " ").title()
        if not cls.__dict__.get("description"):
            doc = (cls.__doc__ or "").strip().splitlines()
            cls.description = doc[0].strip().rstrip(".") if doc else f"Technique {cls.name}"
        cls.cli_names = {s.dest: s.key for s in cls.SETTINGS if s.flag}

    def __init__(self, renderer):
        self.renderer = renderer

    @classmethod
    def setting(cls, key: str) -> Setting:
        return next(s for s in cls.SETTINGS if s.key == key)

    @classmethod
    def add_arguments(cls, parser) -> None:
        """Add this technique's command-line options (``--sm-*``, ``--sv-*``, ``--ao-*``) as one group."""
        flagged = [s for s in cls.SETTINGS if s.flag]
        if flagged:
            group = parser.add_argument_group(cls.cli_title or cls.name)
            for s in flagged:
                s.add_argument(group)

    @classmethod
    def settings_from_args(cls, args) -> dict:
        """The settings the command line asked for (only those given; defaults fill the rest)."""
        given = {key: getattr(args, dest, None) for dest, key in cls.cli_names.items()}
        return {key: value for key, value in given.items() if value is not None}

    @classmethod
    def resolve(cls, settings: dict | None) -> dict:
        """Defaults overlaid with ``settings``, validated; unknown keys are an error."""
        settings = dict(settings or {})
        settings_mod.validate(cls.SETTINGS, settings, cls.name)  # unknown keys first, before merging
        merged = dict(cls.defaults)
        merged.update(settings)
        return cls.validate(merged)

    @classmethod
    def validate(cls, settings: dict) -> dict:
        """Every setting checked against its declaration, then :meth:`check`."""
        return cls.check(settings_mod.validate(cls.SETTINGS, settings, cls.name))

    @classmethod
    def check(cls, settings: dict) -> dict:
        """Rules across settings (e.g. SSAO's bias below its radius); the default has none."""
        return settings

    def run(self, ctx, settings: dict) -> TechniqueResult:  # pragma: no cover - abstract
        raise NotImplementedError

    def free(self) -> None:
        """Release GPU resources this technique holds."""
