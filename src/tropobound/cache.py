"""A content-addressed disk cache for the work downstream of the fit (joblib.Memory).

Snakemake reruns every job downstream of a changed file, by time stamp. After a
single-station rerun the fleet bound is usually unchanged, and so are most of the
Kalman-check segment covariances and per-station report pages. They are cached on
disk keyed by a hash of their inputs (the arrays themselves, not file names or
times) and of the source of the modules that compute them, so an entry is reused
only when recomputing it would give the same result. Deleting the directory is
always safe.
"""

from __future__ import annotations

import hashlib
import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["memoize", "source_key", "trim"]


def source_key(*modules: str) -> str:
    """SHA-256 of the source of the named modules and the versions of the numerical libraries."""
    h = hashlib.sha256()
    for name in ("numpy", "scipy", "matplotlib") + modules:
        mod = importlib.import_module(name)
        if name.startswith("tropobound"):
            h.update(Path(mod.__file__).read_bytes())
        else:
            h.update(mod.__version__.encode())
    return h.hexdigest()


def _keyed_call(func: Callable, key: str, *args: Any, **kwargs: Any) -> Any:
    return func(*args, **kwargs)


def memoize(func: Callable, cache_dir: str | Path | None, depends: tuple[str, ...] = ()) -> Callable:
    """``func`` cached in ``cache_dir``, keyed on its arguments and on the source of ``depends``.

    ``func`` must be a module-level function whose result depends only on its
    arguments and on the code of the modules named in ``depends`` (its own
    module is always included). With ``cache_dir`` empty or None, ``func``
    itself is returned.
    """
    if not cache_dir:
        return func
    from joblib import Memory

    key = source_key(func.__module__, *depends)
    cached = Memory(str(cache_dir), verbose=0).cache(_keyed_call)

    def call(*args: Any, **kwargs: Any) -> Any:
        return cached(func, key, *args, **kwargs)

    return call


def trim(cache_dir: str | Path | None, max_mb: float) -> None:
    """Drop the least recently used entries until the cache holds at most ``max_mb`` MiB."""
    if cache_dir and Path(cache_dir).exists():
        from joblib import Memory

        Memory(str(cache_dir), verbose=0).reduce_size(bytes_limit=int(max_mb * 2**20))
