"""The extension package: built by Blender's own CLI, installed, enabled, disabled and removed.

Issue 25: the zip holds a licence (GPL-3.0-or-later, as the manifest says), no placeholder website, only the
modules the add-on imports (checked in a child that installs the zip and imports every module of it with no
checkout on the path, and follows the add-on's imports), and a README whose links resolve inside the zip;
``scripts/build_extension.py --help`` answers and creates nothing.
"""

from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
import zipfile

import known_defects
import pytest
from conftest import ROOT

PKG = "bl_ext.user_default.shadow_toolkit"
KEPT_UNIMPORTED: set[str] = set()  # modules kept in the zip though the add-on imports none of them
LEFT_OUT = (
    "shadow_addon/sweep/",
    "shadow_addon/cli.py",
    "shadow_addon/reference/bench/",
    "shadow_addon/reference/fuzz.py",
    "shadow_addon/reference/fuzz_formats.py",
    "shadow_addon/reference/scenes.py",
    "shadow_addon/core/synthetic.py",
    "shadow_addon/core/placement.py",
    "shadow_addon/core/errors.py",
    "shadow_addon/output/sidecar.py",
    "shadow_addon/output/progress.py",
    "shadow_addon/output/naming.py",
)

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
    assert not any(n.startswith(LEFT_OUT) for n in names)  # what only scripts import
    assert "LICENSE" in names


def test_licence_in_repository_and_zip_and_no_placeholder_website(extension_zip):
    with open(os.path.join(ROOT, "LICENSE"), encoding="utf-8") as fh:
        text = fh.read()
    assert text.split()[:3] == ["GNU", "GENERAL", "PUBLIC"] and "Version 3, 29 June 2007" in text
    assert "END OF TERMS AND CONDITIONS" in text and len(text) > 30_000  # the full text, not a notice
    assert zipfile.ZipFile(extension_zip).read("LICENSE").decode("utf-8") == text
    with open(os.path.join(ROOT, "blender_manifest.toml"), encoding="utf-8") as fh:
        manifest = fh.read()
    assert 'license = ["SPDX:GPL-3.0-or-later"]' in manifest
    assert "example.invalid" not in manifest and not re.search(r"^website\s*=", manifest, re.M)


def test_readme_links_in_the_zip_resolve(extension_zip):
    z = zipfile.ZipFile(extension_zip)
    names = set(z.namelist())
    readme = z.read("README.md").decode("utf-8")
    targets = re.findall(r"!?\[[^\]]*\]\(([^)\s]+)\)", readme)
    relative = [t.split("#", 1)[0] for t in targets if "://" not in t and t.split("#", 1)[0]]
    assert [t for t in relative if t not in names] == []
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as fh:
        source = fh.read()
    assert "docs/images/" in source and "](docs/images/" not in readme  # the pictures were there, and went


def test_build_script_help_answers_and_creates_nothing(tmp_path):
    script = os.path.join(ROOT, "scripts", "build_extension.py")
    proc = subprocess.run([sys.executable, script, "--help"], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0 and "OUT_DIR" in proc.stdout and "usage:" in proc.stdout, proc.stderr
    assert os.listdir(tmp_path) == []


def _imports_of(source: str, module: str, is_package: bool) -> set[str]:
    """Modules a file imports by relative import (function-level ones too), as dotted names under the package."""
    base = module.split(".") if is_package else module.split(".")[:-1]
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.level:
            parent = base[: len(base) - (node.level - 1)] if node.level > 1 else base
            mod = ".".join([*parent, *([node.module] if node.module else [])])
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names)
    return out


def _child(zip_path: str, out_dir: str) -> None:
    """Install the zip, then import every module in it with no checkout on ``sys.path`` and follow the
    add-on's imports from its ``__init__.py``; record what failed and what was never reached."""
    import importlib
    import traceback

    import bpy

    rec: dict = {"errors": {}}
    assert bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True) == {
        "FINISHED"
    }
    sys.path[:] = [p for p in sys.path if not os.path.abspath(p or ".").startswith(ROOT)]
    root = os.path.dirname(importlib.import_module(PKG).__file__)
    files = {}
    for folder, _, names in os.walk(root):
        for name in names:
            if name.endswith(".py"):
                rel = os.path.relpath(os.path.join(folder, name), root).replace(os.sep, "/")
                dotted = rel[: -len(".py")].replace("/", ".")
                files[dotted[: -len(".__init__")] if dotted.endswith(".__init__") else dotted] = rel
    for dotted in sorted(files):
        if dotted == "__init__":
            continue
        try:
            importlib.import_module(f"{PKG}.{dotted}")
        except Exception:  # noqa: BLE001 - recorded for the test to show
            rec["errors"][dotted] = traceback.format_exc()
    reached, todo = set(), ["__init__"]
    while todo:
        dotted = todo.pop()
        if dotted in reached or dotted not in files:
            continue
        reached.add(dotted)
        with open(os.path.join(root, files[dotted]), encoding="utf-8") as fh:
            source = fh.read()
        package = files[dotted].endswith("__init__.py")
        for mod in _imports_of(source, "" if dotted == "__init__" else dotted, package):
            mod = mod.strip(".")
            todo.extend(m for m in (mod, *[".".join(mod.split(".")[:i]) for i in range(1, mod.count(".") + 1)]) if m)
    rec["files"] = sorted(files.values())
    rec["unreached"] = sorted(files[d] for d in files if d not in reached)
    rec["from_checkout"] = sorted(
        name
        for name, m in list(sys.modules.items())
        if os.path.abspath(getattr(m, "__file__", None) or "/").startswith(ROOT + os.sep) and "shadow" in name
    )
    with open(os.path.join(out_dir, "record.json"), "w") as fh:
        json.dump(rec, fh, indent=1)


def test_installed_addon_imports_alone_and_ships_only_what_it_imports(tmp_path_factory):
    from conftest import run_installed_child

    proc, _out, rec = run_installed_child(__file__, "extension_imports", tmp_path_factory)
    assert rec is not None, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert rec["errors"] == {}
    assert rec["from_checkout"] == []
    assert len(rec["files"]) > 30 and "shadow_addon/blender/engine.py" in rec["files"]
    assert set(rec["unreached"]) <= KEPT_UNIMPORTED, rec["unreached"]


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


if __name__ == "__main__" and len(sys.argv) == 4 and sys.argv[1] == "--child":
    _child(*sys.argv[2:4])
