"""Provenance of a result: input file digests."""

from __future__ import annotations

import hashlib
from pathlib import Path

__all__ = ["file_sha256", "input_digest"]


def file_sha256(path: str | Path) -> str:
    """Return the SHA-256 of a file's bytes, read in chunks of 1 MiB."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def input_digest(paths) -> tuple[str | list[str], str]:
    """Return a run's input as recorded: the path (or the sorted list of paths, for a set of files) and one SHA-256.

    For several files the digest is the SHA-256 of their paths and digests in order, so it changes when
    any file, or the set, changes.
    """
    if isinstance(paths, (str, Path)):
        return str(paths), file_sha256(paths)
    files = [str(p) for p in paths]
    if len(files) == 1:
        return files[0], file_sha256(files[0])
    h = hashlib.sha256()
    for f in files:
        h.update(f"{f}\0{file_sha256(f)}\n".encode())
    return files, h.hexdigest()
