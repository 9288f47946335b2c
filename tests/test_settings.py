"""A setting is declared once and shows up everywhere: ``--help``, the sidecar, validation, the panel.

A throwaway technique with one declared setting is registered for these tests; nothing
else is written for it, so each place that shows the setting proves it is generated.
"""

from __future__ import annotations

import argparse
import json
import os

import pytest

from shadow_addon.core.settings import Setting

NAME = "zz-throwaway"


def _technique_class():
    from shadow_addon.passes.technique import Technique, TechniqueResult

    class Throwaway(Technique):
        """An AO technique that computes nothing: only its settings matter here."""

        name = NAME
        kind = "ao"
        SETTINGS = (
            Setting(
                "strength",
                0.25,
                "how strong the nothing is",
                min=0.0,
                max=1.0,
                flag="--zz-strength",
                trades="Stronger: more of nothing at no cost",
            ),
        )

        def run(self, ctx, settings):
            return TechniqueResult(info={"strength_seen": settings["strength"]})

    return Throwaway


@pytest.fixture
def throwaway(gpu_ready):
    from shadow_addon.render import registry

    cls = registry.register(_technique_class())
    try:
        yield cls
    finally:
        registry.unregister(NAME)


def test_help_lists_the_flag_with_its_generated_default(throwaway):
    from shadow_addon import cli

    text = cli.build_parser().format_help()
    assert "--zz-strength" in text
    line = " ".join(text[text.rindex("--zz-strength") :].split()[:20])  # the options section, not the usage
    assert "how strong the nothing is" in line and "(default 0.25)" in line and "0..1" in line


def test_the_sidecar_holds_the_setting(throwaway, tmp_path, capsys):
    from shadow_addon import cli

    args = ["--technique", NAME, "--size", "16x12", "--quiet", "--out", str(tmp_path)]
    assert cli.main([*args, "--zz-strength", "0.5"]) == 0
    data = json.loads((tmp_path / f"default_{NAME}.json").read_text())
    assert data["settings"][NAME] == {"strength": 0.5}
    assert data["info"][NAME]["strength_seen"] == 0.5
    assert cli.main(args) == 0
    data = json.loads((tmp_path / f"default_{NAME}.json").read_text())
    assert data["settings"][NAME] == {"strength": 0.25}  # the declared default


def test_validation_refuses_values_outside_the_declared_range(throwaway, tmp_path, capsys):
    from shadow_addon import cli

    with pytest.raises(ValueError, match="strength must be between 0 and 1"):
        throwaway.resolve({"strength": 2.0})
    capsys.readouterr()
    code = cli.main(["--technique", NAME, "--zz-strength", "2", "--size", "16x12", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and "strength" in err and len(err.strip().splitlines()) == 1, err
    assert os.listdir(tmp_path) == []


def test_the_panel_shows_the_setting(throwaway):
    import bpy

    from shadow_addon import blender
    from shadow_addon.blender import properties

    blender.register()
    try:
        st = bpy.context.scene.shadow_toolkit
        group = properties.technique_group(st, NAME)
        assert group is not None and group.strength == pytest.approx(0.25)
        prop = group.bl_rna.properties["strength"]
        assert "how strong" in prop.description.lower() and "--zz-strength" in prop.description
        assert "more of nothing" in prop.description and prop.hard_max == pytest.approx(1.0)
        assert hasattr(bpy.types, "SHADOWTK_PT_technique_zz_throwaway")
        items = {i.identifier: i for i in st.bl_rna.properties["technique"].enum_items}
        # the menu's label and tooltip come from the class (here the fallbacks: title-cased name, docstring line)
        assert items[NAME].name == "Zz Throwaway" and items[NAME].description.startswith("An AO technique")
        assert items[f"{NAME}+shadow-map"].name == "Zz Throwaway + Shadow Map"
        group.strength = 0.75
        assert properties.technique_settings(st, (NAME,)) == {NAME: {"strength": 0.75}}
    finally:
        blender.unregister()
    assert not hasattr(bpy.types, "SHADOWTK_PT_technique_zz_throwaway")


# -- the declaration itself: its pure checks are in tests/unit/test_setting_declaration.py --------------------


def test_flags_parse_to_settings():
    from shadow_addon.passes.shadow_map import ShadowMap

    parser = argparse.ArgumentParser()
    ShadowMap.add_arguments(parser)
    args = parser.parse_args(["--sm-kernel", "3", "--sm-cull-front"])
    assert ShadowMap.settings_from_args(args) == {"kernel": 3, "cull_front": True}
    assert set(ShadowMap.cli_names.values()) == {s.key for s in ShadowMap.SETTINGS if s.flag}
