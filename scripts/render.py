"""Render OBJ meshes (or the built-in scene) with a shadow/AO technique; see ``--help``.

Runs with the project's Python (``python scripts/render.py ...``, the ``bpy`` module) and
inside Blender (``blender -b --factory-startup --python scripts/render.py -- ...``).
All the work is in :mod:`shadow_addon.cli`; this file only finds the package.
"""

import os
import signal
import sys


def _stopped_while_starting(signum, frame):
    """Ctrl-C or SIGTERM while Python and Blender load: nothing is written yet; one line, no traceback."""
    how = "interrupted by Ctrl-C (SIGINT)" if signum == signal.SIGINT else f"stopped by {signal.Signals(signum).name}"
    sys.stderr.write(f"render.py: {how} while starting: nothing written\n")
    sys.stderr.flush()
    os._exit(128 + signum)


if __name__ == "__main__":  # until shadow_addon.cli.main guards the run itself
    for _sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(_sig, _stopped_while_starting)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from shadow_addon.cli import blender_argv, main  # noqa: E402

if __name__ == "__main__":
    code = main(blender_argv())
    for _sig in (signal.SIGINT, signal.SIGTERM):  # the outcome is decided: a late signal changes nothing
        signal.signal(_sig, signal.SIG_IGN)
    sys.exit(code)
