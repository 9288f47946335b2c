"""Build the extension zip with Blender's own extension CLI (``blender_ext.py build``).

    .venv/bin/python scripts/build_extension.py [OUT_DIR]

Validates and builds ``OUT_DIR/shadow_toolkit-<version>.zip`` (default ``build/``; no wheels:
the add-on needs only numpy, which Blender ships) and prints the zip's path.  What goes in is
``blender_manifest.toml``'s ``[build]`` section: the add-on's modules and shaders, the demo mesh,
``README.md`` and ``LICENSE``.  The README's links to files the zip leaves out (the pictures and
pages under ``docs/``) are rewritten to their text, so no link inside the zip points at nothing.
Works with the ``bpy`` wheel's copy of the CLI; with a Blender executable the same is
``blender --command extension build``.
"""

from __future__ import annotations

import argparse
import glob
import os
import re
import subprocess
import sys
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

_LINK = re.compile(r"(!?)\[([^\]]*)\]\(([^)\s]+)\)")


def blender_ext_cli() -> str:
    import bpy

    scripts = bpy.utils.system_resource("SCRIPTS")
    cli = os.path.join(scripts, "addons_core", "bl_pkg", "cli", "blender_ext.py")
    if not os.path.exists(cli):
        raise SystemExit(f"build_extension: Blender's extension CLI was not found at {cli}")
    return cli


def readme_for_zip(text: str, names: set[str]) -> str:
    """README text whose relative links all resolve inside the zip: a link or picture whose file is
    not in ``names`` becomes its text (a picture its alt text); absolute URLs and ``#anchors`` stay."""

    def fix(m: re.Match) -> str:
        bang, label, target = m.groups()
        path = target.split("#", 1)[0]
        if not path or "://" in target or target.startswith("mailto:") or path in names:
            return m.group(0)
        return label if not bang else (f"*{label}*" if label else "")

    return _LINK.sub(fix, text)


def _rewrite_readme(zip_path: str) -> None:
    """Replace the zip's ``README.md`` by :func:`readme_for_zip`'s (entries, order and compression kept)."""
    with zipfile.ZipFile(zip_path) as src:
        infos = src.infolist()
        names = {i.filename for i in infos}
        if "README.md" not in names:
            return
        data = {i.filename: src.read(i.filename) for i in infos}
    fixed = readme_for_zip(data["README.md"].decode("utf-8"), names).encode("utf-8")
    if fixed == data["README.md"]:
        return
    tmp = zip_path + ".tmp"
    with zipfile.ZipFile(tmp, "w") as dst:
        for info in infos:
            dst.writestr(info, fixed if info.filename == "README.md" else data[info.filename])
    os.replace(tmp, zip_path)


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
    _rewrite_readme(zips[-1])
    return zips[-1]


def main(argv=None) -> int:
    doc = __doc__.split("\n\n")
    p = argparse.ArgumentParser(
        prog="build_extension.py",
        description=doc[0] + "\n\n" + doc[2],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "out_dir",
        nargs="?",
        metavar="OUT_DIR",
        help="folder for the zip, made if missing (default: build/ in the repository)",
    )
    args = p.parse_args(argv)
    print(build(args.out_dir))
    return 0


if __name__ == "__main__":
    sys.exit(main())
