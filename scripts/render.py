"""Render OBJ meshes (or the built-in scene) with a shadow/AO technique; see ``--help``.

Runs with the project's Python (``python scripts/render.py ...``, the ``bpy`` module) and
inside Blender (``blender -b --factory-startup --python scripts/render.py -- ...``).
All the work is in :mod:`shadow_addon.cli`; this file only finds the package.
"""

import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from shadow_addon.cli import blender_argv, main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(blender_argv()))
