"""The one error class of bad user input: a ``--light``/``--camera`` spec, a sidecar, a file it names.

Its message is the one line the command line prints (exit code 2); anything that reads what a user typed or
wrote raises it, so the entry points catch one class.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad input for one render; the message is the one line printed."""
