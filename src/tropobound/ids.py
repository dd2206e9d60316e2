"""Station and recording identifiers: the one grammar every input kind is held to.

Identifiers come from the data (the ``station`` coordinate of a residual file,
SINEX site codes, SuomiNet and IMU file names) and become file names of the
workflow's outputs (``results/psd/{station}.nc``) and Snakemake wildcards. So
they are refused unless they match :data:`ID_PATTERN`: letters, digits, ``.``,
``_`` and ``-``, at most 64 characters, starting with a letter, a digit or
``_``. No such id names a directory, climbs out of one (``..``), is absolute,
hidden, empty, or holds markup, braces, white space or control characters;
and two ids that differ only in case are refused too (they would be one file
on a case-insensitive file system).
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from pathlib import Path

from .errors import InputError

__all__ = ["ID_PATTERN", "ID_RULE", "check_id", "check_ids", "id_path", "station_names"]

#: Identifiers allowed as station and recording names.
ID_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]{0,63}")
#: The rule in words, for error messages and documentation.
ID_RULE = "letters, digits, '.', '_' and '-', at most 64 characters, not starting with '.' or '-'"


def _shown(ident: object) -> str:
    text = repr(str(ident))
    return text if len(text) <= 80 else text[:77] + "..."


def check_id(ident: object, source: str | os.PathLike, kind: str = "station") -> str:
    """Return ``ident`` as a string if it is a valid identifier, else raise :class:`InputError`.

    Parameters
    ----------
    ident : object
        The identifier as read (a string, or bytes from netCDF).
    source : path-like
        The file it was read from, named in the error.
    kind : str
        What it identifies ("station", "recording"), named in the error.
    """
    if isinstance(ident, bytes):
        try:
            ident = ident.decode("utf-8")
        except UnicodeDecodeError:
            raise InputError(source, f"{kind} id {ident!r} is not UTF-8 text") from None
    if not isinstance(ident, str):
        raise InputError(source, f"{kind} id {_shown(ident)} is not a string")
    if not ID_PATTERN.fullmatch(ident):
        raise InputError(source, f"{kind} id {_shown(ident)} is refused: ids must be {ID_RULE}")
    return str(ident)


def check_ids(idents: Iterable[object], source: str | os.PathLike, kind: str = "station") -> list[str]:
    """:func:`check_id` for each, then refuse none at all, duplicates and ids equal but for case."""
    out = [check_id(s, source, kind) for s in idents]
    if not out:
        raise InputError(source, f"no {kind}s: the {kind} dimension is empty")
    seen: dict[str, str] = {}
    for s in out:
        k = s.casefold()
        if k in seen:
            if seen[k] == s:
                raise InputError(source, f"duplicate {kind} ids: {s}")
            raise InputError(
                source, f"{kind} ids that differ only in case (one file on some file systems): {seen[k]} and {s}"
            )
        seen[k] = s
    return out


def id_path(directory: str | os.PathLike, ident: str, suffix: str) -> Path:
    """``directory/ident+suffix`` for a valid id, checked to lie inside ``directory``."""
    check_id(ident, str(directory))
    base = Path(directory)
    path = base / f"{ident}{suffix}"
    if os.path.commonpath([os.path.abspath(base), os.path.abspath(path)]) != os.path.abspath(base):
        raise InputError(str(directory), f"id {ident!r} names a path outside the directory")
    return path


def station_names(n: int) -> list[str]:
    """Return the synthetic fleet's deterministic ids ``S000``, ``S001``, ... (zero-padded to the fleet size)."""
    width = max(3, len(str(n - 1)))
    return [f"S{i:0{width}d}" for i in range(n)]
