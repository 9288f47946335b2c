"""The extension package: built by Blender's own CLI, installed, enabled, disabled and removed."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile

import known_defects
import pytest
from conftest import ROOT

pytestmark = pytest.mark.lts  # also on the LTS releases of the version matrix

INSTALL_SCRIPT = r"""
import os, sys, bpy
zip_path = sys.argv[-1]
mod = "bl_ext.user_default.shadow_toolkit"
assert bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                enable_on_install=True) == {"FINISHED"}
assert mod in bpy.context.preferences.addons, "not enabled"
assert hasattr(bpy.types.Scene, "shadow_toolkit"), "properties not registered"
import importlib
core = importlib.import_module(mod + ".shadow_addon.core.mesh")
assert core.__file__.startswith(os.environ["BLENDER_USER_RESOURCES"]), core.__file__
bpy.ops.preferences.addon_disable(module=mod)
assert mod not in bpy.context.preferences.addons
assert not hasattr(bpy.types.Scene, "shadow_toolkit"), "properties left behind"
repos = [r.module for r in bpy.context.preferences.extensions.repos]
assert bpy.ops.extensions.package_uninstall(repo_index=repos.index("user_default"),
                                            pkg_id="shadow_toolkit") == {"FINISHED"}
root = os.path.join(os.environ["BLENDER_USER_RESOURCES"], "extensions", "user_default", "shadow_toolkit")
assert not os.path.exists(root), "files left behind"
print("EXTENSION-OK")
"""


@pytest.fixture(scope="module")
def extension_zip(tmp_path_factory):
    sys.path.insert(0, os.path.join(ROOT, "scripts"))
    try:
        import build_extension
    finally:
        sys.path.pop(0)
    return build_extension.build(str(tmp_path_factory.mktemp("ext")))


def test_zip_contents(extension_zip):
    names = zipfile.ZipFile(extension_zip).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert "shadow_addon/render/renderer.py" in names and "gpu_shaders/composite/composite_frag.glsl" in names
    assert "gpu_shaders/common/fullscreen_vert.glsl" in names  # the one vertex stage of every full-screen pass
    assert not any(n.startswith("wheels/") for n in names)  # nothing bundled: the OBJ reader is our own
    assert [n for n in names if n.startswith("assets/")] == ["assets/dodecahedron.obj"]  # the demo mesh only
    assert any(n.startswith("gpu_shaders/shadow_volume/") for n in names) and "shadow_addon/passes/ssao.py" in names
    assert not any(n.startswith((".venv/", "tests/", ".git/")) for n in names)


def test_install_enable_disable_remove(extension_zip, tmp_path):
    script = tmp_path / "install.py"
    script.write_text(INSTALL_SCRIPT)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    proc = subprocess.run(
        [sys.executable, str(script), extension_zip], env=env, capture_output=True, text=True, timeout=300
    )
    assert known_defects.exit_status_ok(proc.returncode) and "EXTENSION-OK" in proc.stdout, (
        proc.stdout[-2000:] + proc.stderr[-2000:]
    )
