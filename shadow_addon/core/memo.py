"""Per-object memos: values worked out from a :class:`~shadow_addon.core.scene.SceneObject` kept between frames.

Scene objects are plain dataclasses that the bridge makes anew when something changes (a moved object is a
new object, :class:`~shadow_addon.bridge.incremental.KeptScene`), so what the renderer works out per object
(merge signatures, instancing keys) is kept by identity and checked against the object's attribute values
(:func:`object_state`): a frame of the same objects works out nothing again, a frame with one moved object
works out that one.  Nothing here imports Blender or the GPU.
"""

from __future__ import annotations

import operator
from itertools import chain


def object_state(obj) -> tuple:
    """What a per-object memo compares to tell that ``obj`` still holds what it held: its attribute values, then
    its materials' (each by identity, so a matrix, mesh, colour or material value assigned anew is seen; an array
    edited in place is not, as everywhere the core keys on identity).  One flat tuple, so that
    :func:`same_state` compares it at C speed (2,000 objects: about 3 ms a frame)."""
    own = tuple(obj.__dict__.values())
    mats = obj.materials
    if not mats:
        return own
    if any(m is None for m in mats):
        mats = [_NO_MATERIAL if m is None else m for m in mats]
    return own + tuple(chain.from_iterable(map(dict.values, map(vars, mats))))


class _NoMaterial:
    """Stands for a missing material (None) in :func:`object_state`: one value, None."""

    def __init__(self):
        self.none = None


_NO_MATERIAL = _NoMaterial()


def same_state(a: tuple, b: tuple) -> bool:
    """Whether two :func:`object_state` tuples hold the very same values."""
    return len(a) == len(b) and all(map(operator.is_, a, b))


class ObjectMemo:
    """Values worked out per :class:`SceneObject`, kept between frames for the very same object holding the same
    values (:func:`object_state`): a redraw or an F12 that takes the same objects again (a kept depsgraph, an
    unchanged viewport) asks for 2,000 objects' merge signatures or instancing keys and gets them without
    working them out; a moved object (a new object, or a matrix assigned anew) is worked out again.  Entries of
    objects not asked for since the :meth:`round` before the last are dropped, so the memo holds one scene's
    objects, not a session's.  ``stats``: ``made`` / ``kept``."""

    def __init__(self):
        self._old: dict = {}
        self._new: dict = {}
        self.stats = {"made": 0, "kept": 0}

    def get(self, obj, make, state: tuple | None = None):
        """``make(obj)``, or the value kept for ``obj`` when it holds what it held then (``state``: its
        :func:`object_state`, when the caller has it already)."""
        state = object_state(obj) if state is None else state
        k = id(obj)
        entry = self._new.get(k) or self._old.get(k)
        if entry is not None and entry[0] is obj and same_state(entry[1], state):
            self.stats["kept"] += 1
        else:
            entry = (obj, state, make(obj), {})
            self.stats["made"] += 1
        self._new[k] = entry
        return entry[2]

    def extra(self, obj, name: str, make):
        """``make(obj)`` kept beside the value :meth:`get` gave for ``obj`` in this round or the last (made once
        per entry, so a value only some frames need, such as a merged bucket's member colours, is kept as long as
        the object is); made afresh for an object the memo does not hold."""
        k = id(obj)
        entry = self._new.get(k) or self._old.get(k)
        if entry is None or entry[0] is not obj:
            return make(obj)
        extras = entry[3]
        if name not in extras:
            extras[name] = make(obj)
        return extras[name]

    def round(self) -> None:
        """One frame's asking is over: what was not asked for in it is dropped at the next round."""
        self._old, self._new = self._new, {}

    def clear(self) -> None:
        self._old, self._new = {}, {}
