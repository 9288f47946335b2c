"""A progress bar for the long scripts (``compare.py``, ``bench.py``): tqdm where it is installed and stdout is a
terminal, nothing otherwise.

tqdm is optional (a stock Blender has none): without it, with ``quiet`` or when stdout is not a terminal (a log
file, a pipe, a test), :class:`Progress` draws nothing and its lines print as plain lines (none when ``quiet``).
"""

from __future__ import annotations

import sys


class Progress:
    """``step(text)`` says what runs now (the step before it is done); ``write(line)`` prints a line above the bar."""

    def __init__(self, total: int = 0, desc: str = "", quiet: bool = False, unit: str = "step", stream=None):
        self.quiet = quiet
        self.bar = None
        self.started = False
        stream = stream or sys.stdout
        if quiet or not getattr(stream, "isatty", lambda: False)():
            return
        try:
            from tqdm import tqdm
        except ImportError:
            return
        self.bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True, leave=False)

    def set_total(self, total: int) -> None:
        if self.bar is not None:
            self.bar.reset(total=total)

    def step(self, text: str = "") -> None:
        if self.bar is not None:
            if self.started:
                self.bar.update(1)
            self.bar.set_postfix_str(text)  # drawn now: the step that has just begun
            self.started = True

    def write(self, line: str = "") -> None:
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.write(line, file=sys.stdout)
        else:
            print(line, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.update(1 if self.started else 0)
            self.bar.close()
            self.bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
