"""Shader interfaces declared once, in Python: push constants, defines and std140 uniform blocks.

A shader's interface used to be written three times: the ``(type, name)`` push-constant list, the
dict of values set before a draw, and the GLSL text of its uniform blocks next to hand-counted
offsets into a numpy array.  Here each is one declaration that produces the others:

- :class:`Uniform` is one push constant with its comment; a technique setting that reaches a
  shader says so in its :class:`~shadow_addon.core.settings.Setting` row (``glsl="FLOAT"``), and
  :func:`setting_uniforms` makes its :class:`Uniform`.  :class:`PushConstants` is an ordered set of
  them: iterating it gives the ``(type, name)`` tuples ``GPUShaderCreateInfo.push_constant`` and
  ``gpu_util.set_push_constants`` take, and :meth:`PushConstants.values` fills the values dict
  from the resolved settings plus what the frame computes.
- :func:`setting_defines` turns settings declared with ``define="NAME"`` into shader defines
  (a choice becomes its index and every choice gets ``NAME_<CHOICE>``), the same codes the Python
  side compares against.
- :class:`Struct` is a GLSL struct declared as :class:`Field` rows: :meth:`Struct.glsl` writes its
  text (and that of the structs it holds) and :attr:`Struct.dtype` is a numpy structured dtype
  with the std140 offsets, so ``np.zeros((), block.dtype)`` is the buffer to fill by field name
  and ``.tobytes()`` is what ``GPUUniformBuf`` takes.

Nothing here imports ``bpy`` or ``gpu``: interfaces are plain data, tested anywhere
(``tests/unit/test_shader_iface.py``).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass

import numpy as np

# -- push constants -------------------------------------------------------------------------------

PUSH_TYPES = ("BOOL", "INT", "UINT", "FLOAT", "VEC2", "VEC3", "VEC4", "IVEC2", "IVEC3", "IVEC4", "MAT3", "MAT4")
"""The push-constant types ``GPUShaderCreateInfo.push_constant`` takes (the ones used here)."""


@dataclass(frozen=True)
class Uniform:
    """One push constant: its type, its GLSL name, what it means, and the setting it comes from.

    ``setting`` names the technique setting whose resolved value it carries (``None``: the frame
    computes the value and passes it to :meth:`PushConstants.values`)."""

    type: str
    name: str
    doc: str = ""
    setting: str | None = None

    def __post_init__(self):
        if self.type not in PUSH_TYPES:
            raise ValueError(f"uniform {self.name!r}: type must be one of {', '.join(PUSH_TYPES)}, got {self.type!r}")

    @property
    def declaration(self) -> tuple[str, str]:
        return (self.type, self.name)


def setting_uniforms(settings: Iterable) -> dict[str, Uniform]:
    """key -> :class:`Uniform` of every setting declared with ``glsl`` (its push-constant type)."""
    return {
        s.key: Uniform(s.glsl, s.uniform or s.key, s.help, setting=s.key) for s in settings if getattr(s, "glsl", "")
    }


class PushConstants:
    """An ordered set of :class:`Uniform`: what one shader declares and what is set before its draw.

    Iterating yields ``(type, name)`` tuples, so an instance goes wherever a declaration list
    went (``gpu_util.fullscreen_shader(push_constants=...)``, ``set_push_constants``).  The order
    is the declaration order: Blender pads push constants by it (``gpu_util.push_constant_bytes``).
    """

    def __init__(self, *uniforms: Uniform):
        names = [u.name for u in uniforms]
        if len(set(names)) != len(names):
            raise ValueError(f"push constants declared twice: {sorted({n for n in names if names.count(n) > 1})}")
        self.uniforms = tuple(uniforms)

    def __iter__(self) -> Iterator[tuple[str, str]]:
        return iter(u.declaration for u in self.uniforms)

    def __len__(self) -> int:
        return len(self.uniforms)

    def __repr__(self) -> str:
        return f"PushConstants({', '.join(u.name for u in self.uniforms)})"

    def __eq__(self, other) -> bool:
        return tuple(self) == tuple(other)

    def __hash__(self) -> int:
        return hash(tuple(self))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(u.name for u in self.uniforms)

    def without(self, *names: str) -> PushConstants:
        """The same list less ``names`` (a shader variant that does not read them does not declare them)."""
        return PushConstants(*(u for u in self.uniforms if u.name not in names))

    def renamed(self, old: str, new: str, doc: str | None = None) -> PushConstants:
        """The same list with ``old`` declared as ``new`` (a variant that reads it with another meaning)."""
        return PushConstants(
            *(
                Uniform(u.type, new, u.doc if doc is None else doc, u.setting) if u.name == old else u
                for u in self.uniforms
            )
        )

    def values(self, settings: Mapping | None = None, **computed) -> dict:
        """name -> value for every declared uniform: from ``settings`` (resolved technique settings)
        for those that carry a setting, from ``computed`` for the rest (``computed`` wins)."""
        settings = settings or {}
        out = {}
        for u in self.uniforms:
            if u.name in computed:
                out[u.name] = computed[u.name]
            elif u.setting is not None and u.setting in settings:
                out[u.name] = settings[u.setting]
            else:
                raise KeyError(f"push constant {u.name!r}: no value (give it or the setting {u.setting!r})")
        return out


# -- defines --------------------------------------------------------------------------------------


def choice_codes(setting) -> dict[str, int]:
    """A choice setting's codes: choice -> its index (what the shader's define compares with)."""
    return {c: i for i, c in enumerate(setting.choices)}


def define_name(prefix: str, choice: str) -> str:
    """``("FILTER", "pcss")`` -> ``"FILTER_PCSS"`` (``-`` becomes ``_``)."""
    return f"{prefix}_{choice.upper().replace('-', '_')}"


def setting_defines(settings: Iterable, values: Mapping) -> dict[str, object]:
    """Defines of every setting declared with ``define``: its value (a choice: its code, a bool:
    0/1) and, for a choice, ``NAME_<CHOICE>`` for each choice, so GLSL compares by name."""
    out: dict[str, object] = {}
    for s in settings:
        name = getattr(s, "define", "")
        if not name:
            continue
        value = values[s.key]
        if s.kind == "choice":
            codes = choice_codes(s)
            out[name] = codes[value]
            out.update({define_name(name, c): code for c, code in codes.items()})
        elif s.kind == "bool":
            out[name] = int(bool(value))
        else:
            out[name] = value
    return out


# -- std140 uniform blocks ------------------------------------------------------------------------

# GLSL type -> (numpy scalar, shape, std140 base alignment, size in bytes)
_STD140 = {
    "float": ("<f4", (), 4, 4),
    "int": ("<i4", (), 4, 4),
    "uint": ("<u4", (), 4, 4),
    "vec2": ("<f4", (2,), 8, 8),
    "vec3": ("<f4", (3,), 16, 12),
    "vec4": ("<f4", (4,), 16, 16),
    "ivec2": ("<i4", (2,), 8, 8),
    "ivec3": ("<i4", (3,), 16, 12),
    "ivec4": ("<i4", (4,), 16, 16),
    "uvec4": ("<u4", (4,), 16, 16),
    "mat4": ("<f4", (4, 4), 16, 64),
}


def _round_up(n: int, to: int) -> int:
    return -(-n // to) * to


@dataclass(frozen=True)
class Field:
    """One member of a :class:`Struct`: a GLSL type name (or a :class:`Struct`), its name, its comment.

    ``count`` makes it an array; ``count_name`` is the define GLSL spells its length with
    (``slots[MAX_SLOTS]``).  A ``mat4`` field holds columns: assign ``matrix.T`` to it."""

    type: object
    name: str
    doc: str = ""
    count: int = 0
    count_name: str = ""

    @property
    def glsl_type(self) -> str:
        return self.type.name if isinstance(self.type, Struct) else self.type


class Struct:
    """A GLSL struct with std140 layout, declared once: :meth:`glsl` writes it, :attr:`dtype` packs it.

    ``defines`` are written before the struct (array lengths the GLSL spells by name).  std140:
    a scalar aligns to 4 bytes, a ``vec2`` to 8, ``vec3``/``vec4``/``mat4``/structs/array elements to 16;
    an array's elements are 16-byte aligned, so arrays of scalars or ``vec2`` are refused (declare
    a ``vec4``: the layout would otherwise hide 12 bytes of padding per element).
    """

    def __init__(self, name: str, fields: Iterable[Field], doc: str = "", defines: Mapping[str, object] | None = None):
        self.name = name
        self.fields = tuple(fields)
        self.doc = doc
        self.defines = dict(defines or {})
        self.dtype = self._layout()

    def __repr__(self) -> str:
        return f"Struct({self.name}, {self.dtype.itemsize} bytes)"

    # -- layout ------------------------------------------------------------------------------------
    def _member(self, f: Field) -> tuple[object, int, int]:
        """(numpy format, alignment, size) of one field."""
        if isinstance(f.type, Struct):
            fmt, align, size = f.type.dtype, 16, f.type.dtype.itemsize
        elif f.type in _STD140:
            scalar, shape, align, size = _STD140[f.type]
            fmt = np.dtype((scalar, shape)) if shape else np.dtype(scalar)
        else:
            raise ValueError(f"struct {self.name}: field {f.name!r} has unknown type {f.type!r}")
        if f.count:
            if size % 16:
                raise ValueError(
                    f"struct {self.name}: array {f.name!r} of {f.glsl_type} would be padded to 16 bytes "
                    "per element in std140: declare it as vec4/ivec4"
                )
            fmt = np.dtype((fmt, (f.count,)))
            align, size = 16, size * f.count
        return fmt, align, size

    def _layout(self) -> np.dtype:
        names, formats, offsets = [], [], []
        offset = 0
        for f in self.fields:
            fmt, align, size = self._member(f)
            offset = _round_up(offset, align)
            names.append(f.name)
            formats.append(fmt)
            offsets.append(offset)
            offset += size
        return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": _round_up(offset, 16)})

    def offset(self, name: str) -> int:
        """Byte offset of field ``name`` (std140)."""
        return self.dtype.fields[name][1]

    def zeros(self, shape=()) -> np.ndarray:
        """A zeroed record (or array of records) to fill by field name; ``.tobytes()`` is the buffer."""
        return np.zeros(shape, self.dtype)

    # -- GLSL --------------------------------------------------------------------------------------
    def nested(self) -> list[Struct]:
        """The structs this one holds, innermost first, then itself (each once)."""
        out: list[Struct] = []
        for f in self.fields:
            if isinstance(f.type, Struct):
                out += [s for s in f.type.nested() if s not in out]
        return out + [self]

    def _text(self) -> str:
        lines = [f"/* {self.doc} */"] if self.doc else []
        lines.append(f"struct {self.name} {{")
        for f in self.fields:
            count = f"[{f.count_name or f.count}]" if f.count else ""
            comment = f" /* {f.doc} */" if f.doc else ""
            lines.append(f"  {f.glsl_type} {f.name}{count};{comment}")
        lines.append("};")
        return "\n".join(lines) + "\n"

    def glsl(self) -> str:
        """The GLSL typedef source: the defines, then every nested struct and this one."""
        return glsl_typedefs(self)


def glsl_typedefs(*structs: Struct) -> str:
    """GLSL source declaring ``structs`` and everything they hold, each struct and define once."""
    ordered: list[Struct] = []
    for s in structs:
        ordered += [n for n in s.nested() if n not in ordered]
    defines: dict[str, object] = {}
    for s in ordered:
        defines.update(s.defines)
    head = "".join(f"#define {k} {v}\n" for k, v in defines.items())
    return head + "".join(s._text() for s in ordered)
