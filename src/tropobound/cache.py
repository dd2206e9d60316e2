"""A content-addressed disk cache for the fleet's work after the PSD jobs, that never runs code on load.

Snakemake reruns every job downstream of a changed file, by time stamp. After a
single-station rerun the fleet envelope and bound are usually unchanged, and so
are the fit's linear programs, most of the Kalman-check segment covariances and
the report's figure pages. They are cached on
disk keyed by a hash of their inputs (the arrays themselves, not file names or
times) and of the source of the modules that compute them (the function's module
and every ``tropobound`` module it imports, transitively), so an entry is reused
only when recomputing it would give the same result. Deleting the directory is
always safe.

Trust model. An entry is data, never code: arrays are stored as ``.npy`` read
with ``allow_pickle=False``, bytes as raw files, and the structure as JSON. Each
entry records the SHA-256 of every part and an HMAC-SHA256 over the key and
those digests, made with a secret key kept in the cache directory (``.key``,
mode 0600, created on first use). An entry whose parts or HMAC do not match,
planted by anyone who cannot read the key or corrupted on disk, is deleted,
logged and recomputed. The directory is created mode 0700 and entries 0600. A
key file that is readable by others or owned by another user is not trusted:
the cache is then bypassed with a warning.
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import hmac
import importlib.util
import io
import json
import logging
import os
import secrets
import shutil
import tempfile
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["memoize", "source_key", "module_closure", "trim", "CACHE_FORMAT"]

log = logging.getLogger("tropobound")

#: Version of the entry layout; part of every key.
CACHE_FORMAT = "tropobound-cache-2"
_KEY_FILE = ".key"
_META = "entry.json"


@cache
def module_closure(name: str) -> tuple[str, ...]:
    """Return the ``tropobound`` modules that ``name`` imports, directly or not, itself included."""
    root = name.split(".")[0]
    seen: set[str] = set()
    todo = [name]
    while todo:
        mod = todo.pop()
        if mod in seen:
            continue
        try:
            spec = importlib.util.find_spec(mod)
        except (ImportError, AttributeError, ValueError):  # `from .models import FOGM`: a name, not a module
            spec = None
        if spec is None or spec.origin is None or not spec.origin.endswith(".py"):
            continue
        seen.add(mod)
        tree = ast.parse(Path(spec.origin).read_text())
        package = mod if spec.submodule_search_locations else mod.rpartition(".")[0]
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                todo += [a.name for a in node.names if a.name.split(".")[0] == root]
            elif isinstance(node, ast.ImportFrom):
                base = (
                    importlib.util.resolve_name("." * node.level + (node.module or ""), package)
                    if node.level
                    else (node.module or "")
                )
                if base.split(".")[0] != root:
                    continue
                todo.append(base)
                todo += [f"{base}.{a.name}" for a in node.names]  # `from . import x` names a module
    return tuple(sorted(seen))


def source_key(*modules: str) -> str:
    """Return the SHA-256 of the named modules' code and of the numerical libraries' versions.

    The source of the named modules and of every ``tropobound`` module they import, and the versions of the numerical
    libraries.
    """
    h = hashlib.sha256(CACHE_FORMAT.encode())
    for name in ("numpy", "scipy", "matplotlib"):
        h.update(f"{name}={importlib.import_module(name).__version__};".encode())
    for name in sorted({m for mod in modules for m in module_closure(mod)}):
        h.update(name.encode() + b"\0" + Path(importlib.util.find_spec(name).origin).read_bytes())
    return h.hexdigest()


def _feed(h: Any, v: Any) -> None:
    """Hash a value by its type and content (arrays by dtype, shape and bytes); refuse what is not data."""
    if isinstance(v, np.ndarray):
        if v.dtype.hasobject:
            for x in v.ravel():
                _feed(h, x)
            h.update(f"O{v.shape};".encode())
            return
        h.update(f"A{v.dtype.str}{v.shape};".encode())
        h.update(np.ascontiguousarray(v).tobytes())
    elif isinstance(v, (bytes, bytearray)):
        h.update(f"B{len(v)};".encode() + bytes(v))
    elif isinstance(v, str):
        h.update(f"S{len(v.encode())};".encode() + v.encode())
    elif v is None or isinstance(v, (bool, int, float, np.generic)):
        h.update(f"N{type(v).__name__}:{v!r};".encode())
    elif isinstance(v, (tuple, list)):
        h.update(f"L{type(v).__name__}{len(v)};".encode())
        for x in v:
            _feed(h, x)
    elif isinstance(v, dict):
        h.update(f"D{len(v)};".encode())
        for k in sorted(v, key=repr):
            _feed(h, k)
            _feed(h, v[k])
    else:
        raise TypeError(f"cannot key a cache entry on a {type(v).__name__}")


def _argument_hash(func: Callable, args: tuple, kwargs: dict) -> str:
    h = hashlib.sha256(f"{func.__module__}.{func.__qualname__};".encode())
    _feed(h, (args, kwargs))
    return h.hexdigest()


# -- values <-> parts -----------------------------------------------------------------------------


def _encode(value: Any, parts: list[tuple[str, bytes]]) -> Any:
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            raise TypeError("object arrays are not cached")
        buf = io.BytesIO()
        np.save(buf, value, allow_pickle=False)
        parts.append((f"p{len(parts)}.npy", buf.getvalue()))
        return {"array": parts[-1][0]}
    if isinstance(value, (bytes, bytearray)):
        parts.append((f"p{len(parts)}.bin", bytes(value)))
        return {"bytes": parts[-1][0]}
    if isinstance(value, (tuple, list)):
        return {"tuple" if isinstance(value, tuple) else "list": [_encode(v, parts) for v in value]}
    if value is None or isinstance(value, (bool, int, float, str)):
        return {"json": value}
    if isinstance(value, np.generic):
        return {"json": value.item()}
    raise TypeError(f"values of type {type(value).__name__} are not cached")


def _decode(node: Any, read: Callable[[str], bytes]) -> Any:
    ((kind, v),) = node.items()
    if kind == "array":
        return np.load(io.BytesIO(read(v)), allow_pickle=False)
    if kind == "bytes":
        return read(v)
    if kind in ("tuple", "list"):
        out = [_decode(x, read) for x in v]
        return tuple(out) if kind == "tuple" else out
    if kind == "json":
        return v
    raise ValueError(f"unknown part kind {kind!r}")


# -- the store --------------------------------------------------------------------------------------


class _Store:
    """Entries under ``root/<key[:2]>/<key>/``, authenticated with the key in ``root/.key``."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True, mode=0o700)
        self.secret = self._secret()

    def _secret(self) -> bytes | None:
        path = self.root / _KEY_FILE
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            st = path.lstat()
            if not path.is_file() or path.is_symlink() or st.st_uid != os.getuid() or st.st_mode & 0o077:
                log.warning("cache %s: key file %s is not a private file of this user; cache bypassed", self.root, path)
                return None
            data = path.read_bytes()
            return data if len(data) >= 32 else None
        with os.fdopen(fd, "wb") as fh:
            data = secrets.token_bytes(32)
            fh.write(data)
        return data

    def _mac(self, key: str, meta: dict) -> str:
        body = json.dumps({"key": key, "tree": meta["tree"], "parts": meta["parts"]}, sort_keys=True).encode()
        return hmac.new(self.secret, body, hashlib.sha256).hexdigest()

    def _dir(self, key: str) -> Path:
        return self.root / key[:2] / key

    def load(self, key: str) -> tuple[bool, Any]:
        d = self._dir(key)
        meta_path = d / _META
        if not meta_path.is_file():
            return False, None
        try:
            meta = json.loads(meta_path.read_text())
            if not hmac.compare_digest(str(meta.get("hmac", "")), self._mac(key, meta)):
                raise ValueError("its HMAC does not match")

            def read(name: str) -> bytes:
                if name not in meta["parts"] or Path(name).name != name:
                    raise ValueError(f"part {name!r} is not recorded")
                data = (d / name).read_bytes()
                if hashlib.sha256(data).hexdigest() != meta["parts"][name]:
                    raise ValueError(f"part {name} does not match its digest")
                return data

            value = _decode(meta["tree"], read)
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            log.warning("cache entry %s failed its check (%s): deleted, recomputed", d, exc)
            shutil.rmtree(d, ignore_errors=True)
            return False, None
        with contextlib.suppress(OSError):
            os.utime(meta_path)  # least recently used order for trim()
        return True, value

    def save(self, key: str, value: Any) -> None:
        parts: list[tuple[str, bytes]] = []
        try:
            tree = _encode(value, parts)
        except TypeError as exc:
            log.info("cache: not stored (%s)", exc)
            return
        meta = {"tree": tree, "parts": {n: hashlib.sha256(b).hexdigest() for n, b in parts}}
        meta["hmac"] = self._mac(key, meta)
        d = self._dir(key)
        d.parent.mkdir(exist_ok=True, mode=0o700)
        tmp = Path(tempfile.mkdtemp(prefix=f".{key[:8]}.", dir=d.parent))  # mode 0700
        try:
            for name, data in parts:
                (tmp / name).write_bytes(data)
                os.chmod(tmp / name, 0o600)
            (tmp / _META).write_text(json.dumps(meta))
            os.chmod(tmp / _META, 0o600)
            try:
                os.rename(tmp, d)
            except OSError:  # another process stored the same entry first
                shutil.rmtree(tmp, ignore_errors=True)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise


def memoize(func: Callable, cache_dir: str | Path | None, depends: tuple[str, ...] = ()) -> Callable:
    """``func`` cached in ``cache_dir``, keyed on its arguments and on the source of ``depends``.

    ``func`` must be a module-level function whose result depends only on its
    arguments and on the code of the modules named in ``depends`` (its own
    module and what it imports are always included), and whose result is
    made of numpy arrays (not object arrays), bytes, numbers, strings, None
    and tuples or lists of these. With ``cache_dir`` empty or None, ``func``
    itself is returned.
    """
    if not cache_dir:
        return func
    store = _Store(cache_dir)
    if store.secret is None:
        return func
    code = source_key(func.__module__, *depends)

    def call(*args: Any, **kwargs: Any) -> Any:
        key = hashlib.sha256(f"{code}:{_argument_hash(func, args, kwargs)}".encode()).hexdigest()
        hit, value = store.load(key)
        if hit:
            return value
        value = func(*args, **kwargs)
        store.save(key, value)
        return value

    return call


def trim(cache_dir: str | Path | None, max_mb: float) -> None:
    """Drop the least recently used entries until the cache holds at most ``max_mb`` MiB."""
    if not cache_dir or not Path(cache_dir).is_dir():
        return
    entries = []
    for meta in Path(cache_dir).glob(f"*/*/{_META}"):
        d = meta.parent
        with contextlib.suppress(OSError):
            size = sum(p.stat().st_size for p in d.iterdir())
            entries.append((meta.stat().st_mtime, size, d))
    total = sum(s for _, s, _ in entries)
    for _, size, d in sorted(entries, key=lambda e: e[0]):
        if total <= max_mb * 2**20:
            break
        shutil.rmtree(d, ignore_errors=True)
        total -= size
