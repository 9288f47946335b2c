"""Build the extension zip with Blender's own extension CLI (``blender_ext.py build``).

Validates and builds ``build/shadow_toolkit-<version>.zip`` (no wheels: the add-on needs only
numpy, which Blender ships).  Prints the zip's path.
Works with the ``bpy`` wheel's copy of the CLI; with a Blender executable the same is
``blender --command extension build``.
"""

from __future__ import annotations

import glob
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def blender_ext_cli() -> str:
    import bpy

    scripts = bpy.utils.system_resource("SCRIPTS")
    cli = os.path.join(scripts, "addons_core", "bl_pkg", "cli", "blender_ext.py")
    if not os.path.exists(cli):
        raise SystemExit(f"build_extension: Blender's extension CLI was not found at {cli}")
    return cli


def build(out_dir: str | None = None) -> str:
    out_dir = out_dir or os.path.join(ROOT, "build")
    os.makedirs(out_dir, exist_ok=True)
    cli = blender_ext_cli()
    subprocess.run([sys.executable, cli, "validate", ROOT], check=True, stdout=subprocess.DEVNULL)
    subprocess.run(
        [sys.executable, cli, "build", "--source-dir", ROOT, "--output-dir", out_dir],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    zips = sorted(glob.glob(os.path.join(out_dir, "shadow_toolkit-*.zip")), key=os.path.getmtime)
    return zips[-1]


if __name__ == "__main__":
    print(build(sys.argv[1] if len(sys.argv) > 1 else None))
