"""Scene-level settings of the toolkit, stored in ``Scene.shadow_toolkit``.

The technique settings are not written out by hand: every technique registered in
:mod:`shadow_addon.passes` (``load_all()``) gets a property group built from its
``defaults`` dict when the add-on registers, so a technique that lands later shows up in
the UI without touching this file.  The property type follows the default's Python type;
enum items, tooltips and the mapping to command-line flags come from the technique's own
``add_arguments`` (its argparse ``choices`` and ``help``), with a short note on what the
setting trades appended where we know it.  :func:`technique_settings` turns the groups
back into the ``settings={name: {...}}`` dict that :meth:`Renderer.render` takes.
"""

from __future__ import annotations

import argparse
import re

import bpy

from ..render import registry as technique_registry

TECHNIQUE_ITEMS = (
    ("none", "None", "Bare lit render: Lambert shading and ambient, no shadows or AO"),
    ("shadow-map", "Shadow Map", "Depth maps per light, filtered: fast, approximate (acne, peter-panning, aliasing)"),
    ("shadow-volume", "Shadow Volume", "Silhouette extrusion and z-fail counting: exact hard shadows, more fill rate"),
    ("ssao", "SSAO", "Screen-space ambient occlusion: contact darkening, no light shadows"),
    ("ssao+shadow-map", "SSAO + Shadow Map", "Ambient occlusion combined with shadow maps"),
    ("ssao+shadow-volume", "SSAO + Shadow Volume", "Ambient occlusion combined with shadow volumes"),
)

TRADEOFFS = {
    "size": "Larger maps: finer shadow edges, more memory and depth-pass time",
    "filter": "Wider filters: softer, less aliased edges at more texture taps per pixel",
    "kernel": "Bigger kernel: smoother penumbra, cost grows with its square",
    "bias_constant": "More bias: less shadow acne, but shadows detach from contacts (peter-panning)",
    "bias_slope": "More slope bias: less acne on grazing surfaces, more peter-panning there",
    "normal_offset": "More offset: less acne, thin shadows shrink",
    "cull_front": "Closed meshes: removes acne on lit faces; wrong on open meshes",
    "samples": "More samples: less noise, proportionally more time",
    "radius": "Larger radius: wider, darker occlusion, more cache misses and haloing",
    "bias": "More bias: less self-occlusion, loses fine creases",
    "noise": "Larger noise tile: less banding, needs a wider blur",
    "blur": "Bilateral keeps silhouettes sharp; box is cheaper but bleeds across edges",
    "half_res": "Half resolution: about 4x fewer AO pixels, small loss at edges",
    "mode": "Horizon-based is more accurate per sample; hemisphere is the original method",
    "seed": "Random seed of the kernel and noise: same seed, same image",
    "debug": "Shows the method's internals instead of the shaded image",
    "reuse_depth": "Keep the lights' depth maps while nothing that casts shadows moved: faster redraws, the same image",
}
"""What a setting trades, by key: appended to the technique's own help text in the tooltip."""

RESERVED = {"name", "rna_type", "bl_rna", "id_data"}
"""Setting keys that would clash with ``bpy_struct`` attributes; their property gets a ``p_`` prefix."""

_PROPERTY_GROUPS: dict[str, type] = {}
"""technique name -> its generated PropertyGroup class (filled by :func:`build_classes`)."""

_settings_cls: type | None = None
"""The generated ``SHADOWTK_PG_settings`` (made by :func:`build_classes`, registered by the package)."""

_SPECS: dict[str, dict[str, dict]] = {}
"""technique name -> setting key -> spec (``prop`` name, ``kind``, ``use`` toggle name or None)."""


def load_techniques() -> dict[str, type]:
    """The registry's techniques (one explicit list: :mod:`shadow_addon.render.registry`)."""
    return technique_registry.REGISTRY


def _cli_actions(cls) -> dict[str, argparse.Action]:
    """setting key -> the argparse action of its flag, found by probing ``settings_from_args``."""
    parser = argparse.ArgumentParser(add_help=False)
    try:
        cls.add_arguments(parser)
    except Exception:  # noqa: BLE001 - a technique's CLI is optional for the UI
        return {}
    actions = [a for a in parser._actions if a.dest and a.dest != "help"]
    empty = {a.dest: None for a in actions}
    found: dict[str, argparse.Action] = {}
    for action in actions:
        if action.choices:
            probe = list(action.choices)[0]
        elif isinstance(action, argparse._StoreTrueAction) or action.nargs == 0:
            probe = True
        elif action.type is int:
            probe = 3
        elif action.type is float:
            probe = 0.375
        else:
            probe = "x"
        ns = argparse.Namespace(**{**empty, action.dest: probe})
        try:
            got = cls.settings_from_args(ns) or {}
        except Exception:  # noqa: BLE001 - a probe that does not fit a flag's parser
            got = {}
        for key in got:
            if key in cls.defaults and key not in found:
                found[key] = action
    for key in cls.defaults:  # fall back to the flag's name: --sm-bias-slope -> bias_slope
        if key not in found:
            for action in actions:
                if action.dest.endswith(key):
                    found[key] = action
                    break
    return found


def _label(key: str) -> str:
    return key.replace("_", " ").strip().capitalize()


def _description(cls, key: str, action) -> str:
    parts = []
    extra = getattr(cls, "setting_help", {}) or {}
    if key in extra:
        parts.append(extra[key])
    elif action is not None and action.help:
        parts.append(re.sub(r"%\((\w+)\)s", "", action.help).strip())
        if action.option_strings:
            parts[-1] += f" [{action.option_strings[-1]}]"
    if key in TRADEOFFS:
        parts.append(TRADEOFFS[key])
    if not parts:
        parts.append(f"{cls.name} setting '{key}' (default {cls.defaults[key]!r})")
    text = ". ".join(p.rstrip(".") for p in parts if p) + "."
    return text[:1000]


def _property_for(cls, key: str, default, action):
    """(annotation, kind) for one setting; ``kind`` says how to convert back to the settings dict."""
    name, desc = _label(key), _description(cls, key, action)
    upd = {"update": _update_overlay}
    choices = list(action.choices) if action is not None and action.choices else None
    if isinstance(default, bool):
        return bpy.props.BoolProperty(**upd, name=name, description=desc, default=default), "bool"
    if isinstance(default, str) and choices and default in [str(c) for c in choices]:
        items = [(str(c), str(c).replace("_", " ").capitalize(), desc) for c in choices]
        return bpy.props.EnumProperty(**upd, name=name, description=desc, items=items, default=default), "enum"
    if isinstance(default, str):
        return bpy.props.StringProperty(**upd, name=name, description=desc, default=default), "str"
    if isinstance(default, int):
        low = 0 if default >= 0 else -(2**31) + 1
        soft_max = max(4 * default, 16) if default >= 0 else 2**31 - 1
        return (
            bpy.props.IntProperty(**upd, name=name, description=desc, default=default, min=low, soft_max=soft_max),
            "int",
        )
    if isinstance(default, float):
        kwargs = {"min": 0.0, "soft_max": max(4.0 * default, 1.0)} if default >= 0 else {}
        return (
            bpy.props.FloatProperty(**upd, name=name, description=desc, default=default, precision=4, step=1, **kwargs),
            "float",
        )
    if (
        isinstance(default, (tuple, list))
        and 1 <= len(default) <= 32
        and all(isinstance(v, (int, float)) for v in default)
    ):
        if all(isinstance(v, int) and not isinstance(v, bool) for v in default):
            return bpy.props.IntVectorProperty(
                **upd, name=name, description=desc, default=default, size=len(default)
            ), "ivec"
        return bpy.props.FloatVectorProperty(
            **upd, name=name, description=desc, default=default, size=len(default)
        ), "fvec"
    if default is None:  # "automatic" unless the user overrides: a value plus a use_ toggle
        typ = action.type if action is not None else None
        if choices:
            items = [(str(c), str(c), desc) for c in choices]
            return bpy.props.EnumProperty(**upd, name=name, description=desc, items=items), "enum"
        if typ is int:
            return bpy.props.IntProperty(**upd, name=name, description=desc, default=0), "int"
        if typ is float:
            return bpy.props.FloatProperty(**upd, name=name, description=desc, default=0.0), "float"
        return (
            bpy.props.StringProperty(
                **upd, name=name, description=desc + " Numbers separated by commas give a list (one per light)."
            ),
            "auto",
        )
    return None, None


def _parse_auto(text: str):
    """An "automatic" setting typed as text: ``"1024, 2048"`` -> ``[1024, 2048]``; other text stays text."""
    parts = [p for p in re.split(r"[,\s]+", text.strip()) if p]
    try:
        return [int(p) for p in parts]
    except ValueError:
        pass
    try:
        return [float(p) for p in parts]
    except ValueError:
        return text


def _group_class(tech_cls) -> type:
    """A PropertyGroup class holding one technique's settings."""
    actions = _cli_actions(tech_cls)
    annotations, spec = {}, {}
    for key, default in tech_cls.defaults.items():
        prop_name = f"p_{key}" if key in RESERVED or not key.isidentifier() else key
        ann, kind = _property_for(tech_cls, key, default, actions.get(key))
        if ann is None:
            continue  # a type the UI cannot edit: the technique's default is used
        annotations[prop_name] = ann
        use = None
        if default is None:
            use = f"use_{prop_name}"
            annotations[use] = bpy.props.BoolProperty(
                update=_update_overlay,
                name=f"Set {_label(key)}",
                description=f"Override the automatic {_label(key).lower()}",
                default=False,
            )
        spec[key] = {"prop": prop_name, "kind": kind, "use": use}
    ident = re.sub(r"\W", "_", tech_cls.name)
    cls = type(f"SHADOWTK_PG_{ident}", (bpy.types.PropertyGroup,), {"__annotations__": annotations})
    cls.__doc__ = f"Settings of the {tech_cls.name} technique (generated from its defaults)."
    _SPECS[tech_cls.name] = spec
    return cls


def _enum_identifier(name: str) -> str:
    return re.sub(r"\W", "_", name)


def available_techniques() -> list[tuple[str, str, str]]:
    """Technique enum items: every known combination whose techniques are registered."""
    registry = technique_registry.REGISTRY
    items = [TECHNIQUE_ITEMS[0]]
    seen = {frozenset()}  # a combination is the same whatever order its names are written in
    for ident, label, desc in TECHNIQUE_ITEMS[1:]:
        names = frozenset(ident.split("+"))
        if all(n in registry for n in names):
            items.append((ident, label, desc))
            seen.add(names)
    shadows = sorted(n for n, c in registry.items() if c.kind == "shadow")
    aos = sorted(n for n, c in registry.items() if c.kind == "ao")
    combos = [(n,) for n in shadows + aos] + [(a, s) for a in aos for s in shadows]
    for names in combos:  # techniques we have no label for yet
        if frozenset(names) not in seen:
            ident = "+".join(names)
            items.append((ident, ident.replace("-", " ").replace("+", " + ").title(), f"Technique {ident}"))
            seen.add(frozenset(names))
    return items


def _update_overlay(self, context):
    from . import overlay

    overlay.tag_redraw()


def _update_object(self, context):
    """A checker size change can turn a plane into the floor: re-read that object's mesh."""
    from . import overlay

    overlay.STATE.sync.mark({self.name})
    overlay.tag_redraw()


def _settings_class(technique_groups: dict[str, type]) -> type:
    items = available_techniques()
    ids = [i[0] for i in items]
    default = "shadow-map" if "shadow-map" in ids else (ids[1] if len(ids) > 1 else "none")
    annotations = {
        "technique": bpy.props.EnumProperty(
            name="Technique",
            items=items,
            default=default,
            description="How shadows and ambient occlusion are computed",
            update=_update_overlay,
        ),
        "overlay": bpy.props.BoolProperty(
            name="Live Overlay",
            description="Draw the toolkit's render over the 3D viewport (costs one render per redraw)",
            default=False,
            update=_update_overlay,
        ),
        "overlay_opacity": bpy.props.FloatProperty(
            name="Opacity",
            description="Blend of the overlay over Blender's own viewport drawing",
            default=1.0,
            min=0.0,
            max=1.0,
            subtype="FACTOR",
            update=_update_overlay,
        ),
        "max_triangles": bpy.props.IntProperty(
            name="Triangle Limit",
            description="Scenes above this many triangles are refused by the overlay, renders and the automatic "
            "mesh report, so a huge mesh never freezes the interface (renders take longer above it)",
            default=500_000,
            min=1,
            soft_max=5_000_000,
        ),
        "save_render": bpy.props.BoolProperty(
            name="Save Render",
            description="Also write Render Image's result as an sRGB PNG to the path below",
            default=False,
        ),
        "render_path": bpy.props.StringProperty(
            name="PNG Path",
            description="Where Render Image saves its PNG when Save Render is on",
            default="//shadow_toolkit.png",
            subtype="FILE_PATH",
        ),
        "compare_ao_rays": bpy.props.IntProperty(
            name="AO Rays",
            description="Rays per pixel of the ray-traced AO reference: more is less noisy and slower",
            default=16,
            min=1,
            max=256,
        ),
    }
    for name, group in technique_groups.items():
        annotations[_enum_identifier(name)] = bpy.props.PointerProperty(type=group)
    cls = type("SHADOWTK_PG_settings", (bpy.types.PropertyGroup,), {"__annotations__": annotations})
    cls.__doc__ = "The toolkit's scene settings: technique, its settings, overlay and render options."
    return cls


def build_classes() -> tuple[type, ...]:
    """Generate the property groups from the technique registry (called on every register)."""
    registry = load_techniques()
    _PROPERTY_GROUPS.clear()
    _SPECS.clear()
    for name in sorted(registry):
        _PROPERTY_GROUPS[name] = _group_class(registry[name])
    global _settings_cls
    _settings_cls = _settings_class(dict(_PROPERTY_GROUPS))
    return (*_PROPERTY_GROUPS.values(), _settings_cls)


def technique_group(settings, name: str):
    """The property group of technique ``name`` inside ``Scene.shadow_toolkit`` (None if unknown)."""
    return getattr(settings, _enum_identifier(name), None) if name in _SPECS else None


def technique_specs(name: str) -> dict[str, dict]:
    return _SPECS.get(name, {})


def technique_settings(settings, names=None) -> dict:
    """``{technique: {key: value}}`` from the property groups, for ``Renderer.render(settings=...)``.

    ``names`` limits it to the techniques of one combination (default: every registered one).
    """
    out = {}
    for name in names if names is not None else list(_SPECS):
        group = technique_group(settings, name)
        if group is None:
            continue
        values = {}
        for key, spec in _SPECS[name].items():
            if spec["use"] is not None and not getattr(group, spec["use"]):
                continue
            value = getattr(group, spec["prop"])
            kind = spec["kind"]
            if kind in ("ivec", "fvec"):
                value = tuple(value)
            elif kind == "int":
                value = int(value)
            elif kind == "float":
                value = float(f"{value:.7g}")  # the property is float32: 0.025, not 0.02500000037
            elif kind == "bool":
                value = bool(value)
            elif kind == "auto":
                value = _parse_auto(value)
            values[key] = value
        out[name] = values
    return out


def current_technique(settings) -> tuple[str, ...]:
    """The selected combination as a tuple of technique names (raises ValueError if unavailable)."""
    return technique_registry.parse_technique(settings.technique)


def register_props():
    bpy.types.Scene.shadow_toolkit = bpy.props.PointerProperty(type=_settings_cls)
    bpy.types.Object.shadow_toolkit_use = bpy.props.BoolProperty(
        name="Use in Shadow Toolkit",
        description="Lights: this light takes part in the toolkit's renders (unchecked: ignored)",
        default=True,
        update=_update_overlay,
    )
    bpy.types.Object.shadow_toolkit_checker = bpy.props.FloatProperty(
        name="Checker Size",
        description="Mesh objects: side of the toolkit's checker squares in object units (0: plain colour)",
        default=0.0,
        min=0.0,
        soft_max=10.0,
        update=_update_object,
    )


def unregister_props():
    del bpy.types.Object.shadow_toolkit_checker
    del bpy.types.Object.shadow_toolkit_use
    del bpy.types.Scene.shadow_toolkit
