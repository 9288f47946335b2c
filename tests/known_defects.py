"""Defects of a Blender release itself that a test must tell apart from the toolkit's own, each probed on demand.

- Blender 4.2.23 as a ``bpy`` module dies with SIGSEGV at interpreter exit (``bpy_class_free`` from a
  ``SpaceType`` destructor, after Python is gone) once ``extensions.package_uninstall`` removed an
  extension that had registered a ``PropertyGroup`` with one property that has an ``update`` callback.  4.5.17 and 5.0.1
  exit cleanly.  :func:`exit_status_ok` accepts that status only when a minimal extension, with none
  of the toolkit's code, dies the same way on the running Blender.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys
import tempfile

_MANIFEST = """schema_version = "1.0.0"
id = "exit_probe"
version = "1.0.0"
name = "Exit probe"
tagline = "One property group, for a test"
maintainer = "tests"
type = "add-on"
blender_version_min = "4.2.0"
license = ["SPDX:GPL-3.0-or-later"]
"""

_ADDON = """import bpy


def _changed(self, context):
    pass


class EXITPROBE_PG(bpy.types.PropertyGroup):
    value: bpy.props.FloatProperty(update=_changed)


def register():
    bpy.utils.register_class(EXITPROBE_PG)


def unregister():
    bpy.utils.unregister_class(EXITPROBE_PG)
"""

_SCRIPT = """import sys, bpy
assert bpy.ops.extensions.package_install_files(filepath=sys.argv[-1], repo="user_default",
                                                enable_on_install=True) == {"FINISHED"}
bpy.ops.preferences.addon_disable(module="bl_ext.user_default.exit_probe")
repos = [r.module for r in bpy.context.preferences.extensions.repos]
assert bpy.ops.extensions.package_uninstall(repo_index=repos.index("user_default"),
                                            pkg_id="exit_probe") == {"FINISHED"}
print("PROBE-OK")
"""


@functools.cache
def blender_crashes_at_exit_after_uninstall() -> bool:
    """Whether this Blender dies at exit after uninstalling a minimal extension (a child process, a few seconds)."""
    import bpy

    cli = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")
    with tempfile.TemporaryDirectory() as tmp:
        src = os.path.join(tmp, "src")
        os.mkdir(src)
        for name, text in (("blender_manifest.toml", _MANIFEST), ("__init__.py", _ADDON)):
            with open(os.path.join(src, name), "w", encoding="utf-8") as fh:
                fh.write(text)
        subprocess.run(
            [sys.executable, cli, "build", "--source-dir", src, "--output-dir", tmp],
            check=True,
            capture_output=True,
        )
        script = os.path.join(tmp, "probe.py")
        with open(script, "w", encoding="utf-8") as fh:
            fh.write(_SCRIPT)
        env = dict(os.environ, BLENDER_USER_RESOURCES=os.path.join(tmp, "user"))
        zip_path = os.path.join(tmp, "exit_probe-1.0.0.zip")
        proc = subprocess.run([sys.executable, script, zip_path], env=env, capture_output=True, text=True, timeout=300)
    return "PROBE-OK" in proc.stdout and proc.returncode == -11


def exit_status_ok(returncode: int) -> bool:
    """A child that uninstalled the extension ended well: status 0, or Blender's own exit crash (see above)."""
    return returncode == 0 or (returncode == -11 and blender_crashes_at_exit_after_uninstall())
