"""Scene-level settings of the toolkit, stored in ``Scene.shadow_toolkit``.

The technique settings are not written out here: every technique of
:data:`shadow_addon.render.registry.REGISTRY` gets a property group generated from its
declared ``SETTINGS`` (:class:`shadow_addon.core.settings.Setting`: kind, default, range or
choices, label, tooltip with its flag and what it trades) when the add-on registers, so a
setting added to a technique shows up in the panel without touching this file.  Property
names are the setting keys (``Scene.shadow_toolkit.shadow_map.kernel``), so saved files keep
their values.  :func:`technique_settings` turns the groups back into the
``settings={name: {...}}`` dict that :meth:`Renderer.render` takes.
"""

from __future__ import annotations

import dataclasses
import re

import bpy

from ..core.settings import Setting
from ..render import registry as technique_registry
from . import state

NO_TECHNIQUE = ("none", "None", "Bare lit render: Lambert shading and ambient, no shadows or AO")
"""The menu's first item; every other one comes from the registry (each technique's ``label`` and ``description``)."""

OVERLAY_MODES = (
    (
        "SHADOWS",
        "Shadows over Blender",
        "Multiply Blender's own shading (Solid, Material Preview) by the toolkit's shadow and AO factor; "
        "Blender's outlines, gizmos and text stay as Blender draws them",
    ),
    (
        "REPLACE",
        "Replace",
        "Draw the toolkit's whole picture over the view (what scripts/render.py writes); "
        "it hides what Blender drew beneath it",
    ),
)
"""Live Overlay modes: identifier, label, tooltip."""

RESERVED = {"name", "rna_type", "bl_rna", "id_data"}
"""Setting keys that would clash with ``bpy_struct`` attributes; their property gets a ``p_`` prefix."""

_PROPERTY_GROUPS: dict[str, type] = {}
"""technique name -> its generated PropertyGroup class (filled by :func:`build_classes`)."""

_settings_cls: type | None = None
"""The generated ``SHADOWTK_PG_settings`` (made by :func:`build_classes`, registered by the package)."""


def load_techniques() -> dict[str, type]:
    """The registry's techniques (one explicit list: :mod:`shadow_addon.render.registry`)."""
    return technique_registry.REGISTRY


def _property_for(setting: Setting):
    """The bpy property of one declared setting (its kind, range, choices, label and tooltip); its default
    is the setting's ``blender_default`` where it has one (soft shadows from the lights' sizes)."""
    s = setting if setting.blender_default is None else dataclasses.replace(setting, default=setting.blender_default)
    common = {"name": s.ui_label, "description": s.description(), "update": _update_overlay}
    if s.kind == "bool":
        return bpy.props.BoolProperty(**common, default=s.default)
    if s.kind == "choice":
        items = [(str(c), str(c).replace("_", " ").capitalize(), s.description()) for c in s.choices]
        return bpy.props.EnumProperty(**common, items=items, default=s.default)
    if s.kind == "str":
        return bpy.props.StringProperty(**common, default=s.default)
    if s.kind == "int":
        low = int(s.min) + (1 if s.min_exclusive else 0) if s.min is not None else -(2**31) + 1
        high = int(s.max) if s.max is not None else 2**31 - 1
        soft = s.soft_max if s.soft_max is not None else (high if s.max is not None else max(4 * s.default, 16))
        return bpy.props.IntProperty(**common, default=s.default, min=low, max=high, soft_max=int(soft))
    if s.kind == "float":
        kw = {}
        if s.min is not None:
            kw["min"] = float(s.min)
        if s.max is not None:
            kw["max"] = float(s.max)
        kw["soft_max"] = float(s.soft_max if s.soft_max is not None else (s.max or max(4.0 * s.default, 1.0)))
        return bpy.props.FloatProperty(**common, default=s.default, precision=4, step=1, **kw)
    # int_list: "automatic" unless the user overrides, typed as text (one entry per light)
    common["description"] = s.description() + " Numbers separated by commas give a list (one per light)."
    return bpy.props.StringProperty(**common)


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
    """A PropertyGroup class holding one technique's settings, one property per declared setting."""
    annotations, spec = {}, {}
    for setting in tech_cls.SETTINGS:
        key = setting.key
        prop_name = f"p_{key}" if key in RESERVED or not key.isidentifier() else key
        annotations[prop_name] = _property_for(setting)
        use = None
        if setting.kind == "int_list":
            use = f"use_{prop_name}"
            annotations[use] = bpy.props.BoolProperty(
                update=_update_overlay,
                name=f"Set {setting.ui_label}",
                description=f"Override the automatic {setting.ui_label.lower()}",
                default=False,
            )
        spec[key] = {"prop": prop_name, "kind": setting.kind, "use": use, "label": setting.ui_label}
    ident = re.sub(r"\W", "_", tech_cls.name)
    cls = type(f"SHADOWTK_PG_{ident}", (bpy.types.PropertyGroup,), {"__annotations__": annotations})
    cls.__doc__ = f"Settings of the {tech_cls.name} technique (generated from its declared SETTINGS)."
    state.SPECS[tech_cls.name] = spec
    return cls


def _enum_identifier(name: str) -> str:
    return re.sub(r"\W", "_", name)


def available_techniques() -> list[tuple[str, str, str]]:
    """Technique enum items: none, every registered technique alone, then AO with each shadow technique.

    Identifiers name AO first (``ssao+shadow-map``), as saved files store them; labels and tooltips are the
    techniques' own ``label`` and ``description``.
    """
    registry = technique_registry.REGISTRY
    shadows = [c for c in registry.values() if c.kind == "shadow"]
    aos = [c for c in registry.values() if c.kind == "ao"]
    items = [NO_TECHNIQUE]
    items += [(c.name, c.label, c.description) for c in shadows + aos]
    for a in aos:
        for s in shadows:
            items.append((f"{a.name}+{s.name}", f"{a.label} + {s.label}", f"{a.label} combined with {s.label}"))
    return items


def _update_overlay(self, context):
    state.settings_changed()


def _update_view(self, context):
    """A setting of how the viewport draws (not of what is rendered): redraw, the cached frame stays."""
    state.tag_redraw()


def _view_factor(name: str, description: str, default: float, minimum: float):
    """A share up to 1 (a slider) of how the viewport draws: changing it only redraws (:func:`_update_view`)."""
    return bpy.props.FloatProperty(
        name=name,
        description=description,
        default=default,
        min=minimum,
        max=1.0,
        subtype="FACTOR",
        update=_update_view,
    )


def _update_object(self, context):
    """A checker size change can turn a plane into the floor: re-read that object's mesh."""
    state.STATE.sync.mark({self.name})
    state.settings_changed()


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
            description="Draw the toolkit's shadows (or its whole picture) in the 3D viewport; a render when the "
            "view, the scene or a setting changes, a plain copy on other redraws",
            default=False,
            update=_update_view,
        ),
        "overlay_mode": bpy.props.EnumProperty(
            name="Overlay Mode",
            items=OVERLAY_MODES,
            default="SHADOWS",
            description="What the Live Overlay draws over Blender's viewport",
            update=_update_view,
        ),
        "overlay_opacity": _view_factor(
            "Opacity",
            "Replace: blend of the toolkit's picture over Blender's drawing. "
            "Shadows: strength of the shadows and AO (0: none, 1: as rendered)",
            default=1.0,
            minimum=0.0,
        ),
        "navigate_scale": _view_factor(
            "Navigation Resolution",
            "While the view moves, the overlay and Rendered shading render at this share of the "
            "region's size and refine to full size when it stops (1: always full size)",
            default=0.5,
            minimum=0.1,
        ),
        "max_triangles": bpy.props.IntProperty(
            name="Triangle Limit",
            description="Scenes above this many triangles are refused by the overlay and renders. 0: automatic, "
            "whatever fits in GPU memory (the refusal gives the estimate; SHADOW_TOOLKIT_GPU_MEMORY_MB sets the "
            "budget)",
            default=0,
            min=0,
            soft_max=50_000_000,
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
    state.SPECS.clear()
    for name in sorted(registry):
        _PROPERTY_GROUPS[name] = _group_class(registry[name])
    global _settings_cls
    _settings_cls = _settings_class(dict(_PROPERTY_GROUPS))
    return (*_PROPERTY_GROUPS.values(), _settings_cls)


def technique_group(settings, name: str):
    """The property group of technique ``name`` inside ``Scene.shadow_toolkit`` (None if unknown)."""
    return getattr(settings, _enum_identifier(name), None) if name in state.SPECS else None


def technique_specs(name: str) -> dict[str, dict]:
    return state.SPECS.get(name, {})


def technique_settings(settings, names=None) -> dict:
    """``{technique: {key: value}}`` from the property groups, for ``Renderer.render(settings=...)``.

    ``names`` limits it to the techniques of one combination (default: every registered one).
    """
    out = {}
    for name in names if names is not None else list(state.SPECS):
        group = technique_group(settings, name)
        if group is None:
            continue
        values = {}
        for key, spec in state.SPECS[name].items():
            if spec["use"] is not None and not getattr(group, spec["use"]):
                continue
            value = getattr(group, spec["prop"])
            kind = spec["kind"]
            if kind == "int":
                value = int(value)
            elif kind == "float":
                value = float(f"{value:.7g}")  # the property is float32: 0.025, not 0.02500000037
            elif kind == "bool":
                value = bool(value)
            elif kind == "int_list":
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
