"""Technique settings declared once, as data: everything else is generated from a :class:`Setting`.

A technique lists its settings as a tuple of :class:`Setting` (``Technique.SETTINGS``).  From
that one declaration come:

- the defaults and the sidecar's ``settings`` (``Technique.defaults``, ``Technique.resolve``);
- validation with one-line messages (:meth:`Setting.check`);
- the command-line option with its help text and generated default
  (:meth:`Setting.add_argument`, read back by ``Technique.settings_from_args``);
- the add-on's property and sub-panel row (``blender/properties.py`` reads :attr:`Setting.kind`,
  the range, the choices, :meth:`Setting.description` and :attr:`Setting.ui_label`);
- the shader interface, for a setting that reaches a shader: its push constant (:attr:`Setting.glsl`)
  or define (:attr:`Setting.define`), through :mod:`shadow_addon.core.shader_iface`.

Nothing here imports ``bpy`` or ``gpu``: the declarations are plain data, testable anywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

KINDS = ("bool", "int", "float", "choice", "str", "int_list")


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _num(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


@dataclass(frozen=True)
class Setting:
    """One setting of a technique: key, default, type, range or choices, flag, help, trade-off, label.

    ``kind`` is inferred from the default when not given: ``bool``, ``int``, ``float``,
    ``choice`` (when ``choices`` is given) or ``str``.  ``int_list`` is a list with one entry per
    light whose ``None`` entries (and a ``None`` default) mean "automatic"; its entries obey
    ``min``/``max``.  ``min``/``max`` are inclusive unless ``min_exclusive``.  ``flag`` is the
    command-line option (``None``: the setting has none).  ``help`` says what the setting is,
    ``trades`` what a larger value or another choice costs and buys (the add-on's tooltip adds it).
    """

    key: str
    default: object
    help: str
    kind: str = ""
    choices: tuple = ()
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False
    flag: str | None = None
    metavar: str | None = None
    unit: str = ""
    trades: str = ""
    label: str = ""
    soft_max: float | None = None
    glsl: str = ""
    """The push-constant type (``INT``, ``FLOAT``, ...) when the setting reaches a shader as one
    (``core.shader_iface.setting_uniforms`` makes its declaration from this row)."""
    uniform: str = ""
    """The push constant's GLSL name when it differs from :attr:`key`."""
    define: str = ""
    """The shader define that carries the setting (a choice: its index, plus ``DEFINE_<CHOICE>``)."""
    blender_default: object = None
    """The default in Blender scenes (the add-on's property) where it differs from :attr:`default`, the
    command line's: e.g. soft shadows from the lights' sizes, as Blender's own engines make them."""

    def __post_init__(self):
        if not self.kind:
            if self.choices:
                kind = "choice"
            elif isinstance(self.default, bool):
                kind = "bool"
            elif isinstance(self.default, int):
                kind = "int"
            elif isinstance(self.default, float):
                kind = "float"
            elif isinstance(self.default, str):
                kind = "str"
            else:
                raise TypeError(f"setting {self.key!r}: say its kind (default {self.default!r})")
            object.__setattr__(self, "kind", kind)
        if self.kind not in KINDS:
            raise TypeError(f"setting {self.key!r}: kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.kind == "choice" and self.default not in self.choices:
            raise TypeError(f"setting {self.key!r}: default {self.default!r} is not one of its choices")

    # -- derived names ------------------------------------------------------------------------------
    @property
    def dest(self) -> str | None:
        """The argparse destination of :attr:`flag` (``--sm-size`` -> ``sm_size``)."""
        return self.flag.lstrip("-").replace("-", "_") if self.flag else None

    @property
    def ui_label(self) -> str:
        return self.label or self.key.replace("_", " ").strip().capitalize()

    def range_text(self) -> str:
        """``512..8192`` / ``> 0`` / ``0..100 texels``; empty without a range."""
        if self.min is not None and self.max is not None:
            text = f"{_num(self.min)}..{_num(self.max)}"
        elif self.min is not None:
            text = f"{'>' if self.min_exclusive else '>='} {_num(self.min)}"
        elif self.max is not None:
            text = f"<= {_num(self.max)}"
        else:
            return ""
        return f"{text} {self.unit}".strip()

    def cli_help(self) -> str:
        """The ``--help`` line: what it is, its range and its default (generated, never typed twice)."""
        parts = [self.help]
        if self.kind in ("int", "float") and self.range_text():
            parts.append(self.range_text())
        if self.kind != "bool":
            default = self.default if self.kind != "float" else _num(float(self.default))
            parts[-1] += f" (default {default})"
        return ", ".join(parts)

    def description(self) -> str:
        """The add-on's tooltip: what it is, its flag, and what it trades (Blender caps these at 1000)."""
        text = self.help[:1].upper() + self.help[1:]
        if self.range_text() and self.kind in ("int", "float", "int_list"):
            text += f" ({self.range_text()})"
        if self.flag:
            text += f" [{self.flag}]"
        if self.trades:
            text = text.rstrip(".") + ". " + self.trades
        return (text.rstrip(".") + ".")[:1000]

    # -- command line -----------------------------------------------------------------------------
    def add_argument(self, group) -> None:
        """Add this setting's option to an argparse group (its default is None: "not given")."""
        if not self.flag:
            return
        kw: dict = {"dest": self.dest, "default": None, "help": self.cli_help()}
        if self.kind == "bool":
            kw.update(action="store_const", const=not self.default)
        elif self.kind == "choice":
            kw["choices"] = self.choices
        elif self.kind in ("int", "float"):
            kw["type"] = int if self.kind == "int" else float
            kw["metavar"] = self.metavar or ("N" if self.kind == "int" else "X")
        elif self.kind == "str":
            kw["metavar"] = self.metavar or "TEXT"
        else:
            kw.update(type=self._parse_list, metavar=self.metavar or "N,N,...")
        group.add_argument(self.flag, **kw)

    def _parse_list(self, text: str) -> list:
        import argparse

        try:
            return [None if p.strip().lower() in ("", "auto", "none") else int(p) for p in text.split(",")]
        except ValueError:
            raise argparse.ArgumentTypeError(f"{self.flag} takes integers separated by commas, got {text!r}") from None

    # -- validation -------------------------------------------------------------------------------
    def _in_range(self, v) -> bool:
        if self.min is not None and (v <= self.min if self.min_exclusive else v < self.min):
            return False
        return self.max is None or v <= self.max

    def _range_words(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if self.min is not None and self.max is not None:
            if self.kind == "float":
                return f"between {_num(self.min)} and {_num(self.max)}{unit}"
            return f"from {_num(self.min)} to {_num(self.max)}{unit}"
        if self.min is not None:
            return f"{'above' if self.min_exclusive else 'at least'} {_num(self.min)}{unit}"
        if self.max is not None:
            return f"at most {_num(self.max)}{unit}"
        return ""

    def check(self, value, owner: str):
        """``value`` converted to the setting's plain Python type, or ValueError with one line."""
        where = f"{owner}: {self.key}"
        if self.kind == "bool":
            if isinstance(value, (bool, np.bool_)) or (_is_int(value) and value in (0, 1)):
                return bool(value)
            raise ValueError(f"{where} must be true or false, got {value!r}")
        if self.kind == "choice":
            if isinstance(value, str) and value in self.choices:
                return value
            raise ValueError(f"{where} must be one of {', '.join(map(str, self.choices))}, got {value!r}")
        if self.kind == "str":
            if isinstance(value, str):
                return value
            raise ValueError(f"{where} must be text, got {value!r}")
        if self.kind == "int":
            if not _is_int(value) or not self._in_range(value):
                rng = self._range_words()
                raise ValueError(f"{where} must be an integer{' ' + rng if rng else ''}, got {value!r}")
            return int(value)
        if self.kind == "float":
            if not _is_number(value) or not math.isfinite(float(value)):
                raise ValueError(f"{where} must be a finite number, got {value!r}")
            if not self._in_range(float(value)):
                raise ValueError(f"{where} must be {self._range_words()}, got {_num(float(value))}")
            return float(value)
        # int_list: None (automatic) or one entry per light, None entries automatic
        if value is None:
            return None
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            raise ValueError(f"{where} must be a list (one entry per light), got {value!r}")
        out = []
        for v in value:
            if v is not None and (not _is_int(v) or not self._in_range(v)):
                raise ValueError(f"{where} entries must be integers {self._range_words()}, got {v!r}")
            out.append(None if v is None else int(v))
        return out


def defaults(settings: tuple[Setting, ...]) -> dict:
    """key -> default of a settings tuple (in declaration order)."""
    return {s.key: s.default for s in settings}


def validate(settings: tuple[Setting, ...], values: dict, owner: str) -> dict:
    """Every declared key checked and converted; keys that are not declared are an error."""
    unknown = set(values) - {s.key for s in settings}
    if unknown:
        raise ValueError(f"{owner}: unknown settings {', '.join(sorted(unknown))}")
    out = dict(values)
    for s in settings:
        if s.key in out:
            out[s.key] = s.check(out[s.key], owner)
    return out
