"""Output names: one stem per input of a run, so no render overwrites another one of the same call.

Two meshes with the same file stem (``a/bunny.obj`` and ``b/bunny.obj``) would both write
``bunny_<technique>.png``; the first keeps its stem, a later one gets its folder's name in front
(``b-bunny``) or, where that is taken too, a number (``bunny-2``).  Stems compare case-folded, as a
case-insensitive file system (macOS, Windows) would.  Each rename comes back as a note that the
run's summary line prints.
"""

from __future__ import annotations

import os


def distinct_files(paths: list[str]) -> list[str]:
    """``paths`` without a file named twice (``-o a.obj 'assets/*.obj'``, a symlink to the same file): the
    first mention stays, in order.  Paths that do not exist compare by their spelling (each is refused)."""
    seen, out = set(), []
    for path in paths:
        key = os.path.normcase(os.path.realpath(path))
        if key not in seen:
            seen.add(key)
            out.append(path)
    return out


def file_stem(path: str) -> str:
    """``dir/bunny.obj`` -> ``bunny``."""
    return os.path.splitext(os.path.basename(path))[0]


def unique_stems(paths: list[str], taken: set[str] | None = None) -> tuple[list[str], list[str]]:
    """One distinct stem per path (in order) and a note for each path whose own stem was taken.

    ``taken`` holds stems already in use by the run (case-folded on return, updated in place).
    """
    taken = set() if taken is None else taken
    stems, notes = [], []
    for path in paths:
        stem = file_stem(path)
        name = stem
        if name.casefold() in taken:
            folder = os.path.basename(os.path.dirname(os.path.abspath(path)))
            name = f"{folder}-{stem}" if folder else stem
            n = 2
            while name.casefold() in taken:
                name = f"{stem}-{n}"
                n += 1
            notes.append(f"{path} shares the stem {stem!r} with an earlier input, so its files are named {name}_*")
        taken.add(name.casefold())
        stems.append(name)
    return stems, notes
