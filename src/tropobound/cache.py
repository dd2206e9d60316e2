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
import importlib.metadata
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
from pydantic import BaseModel

__all__ = [
    "Memo",
    "memoize",
    "reuse_outputs",
    "source_key",
    "module_closure",
    "trim",
    "CACHE_FORMAT",
    "REUSE_MAX_INPUT_MB",
]

log = logging.getLogger("tropobound")

#: Version of the entry layout; part of every key.
CACHE_FORMAT = "tropobound-cache-2"
_KEY_FILE = ".key"
_META = "entry.json"


def _import_statements(source: str) -> ast.Module:
    """Return the import statements of ``source`` (at any depth), parsed alone: a fraction of parsing it all.

    A line of a docstring that reads as an import counts too: the closure only grows, and a key only gets stricter.
    """
    lines = source.splitlines()
    found: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        i += 1
        if not line.startswith(("import ", "from ")):
            continue
        while (line.count("(") > line.count(")") or line.endswith("\\")) and i < len(lines):
            line = line.rstrip("\\") + " " + lines[i].strip()
            i += 1
        found.append(line.split("#", 1)[0].rstrip())
    try:
        return ast.parse("\n".join(found))
    except SyntaxError:  # "from" or "import" opening a line of a string: parse the whole source
        return ast.parse(source)


def _imported(tree: ast.AST, package: str, root: str) -> list[str]:
    """Return the modules under ``root`` that the parsed source ``tree`` imports (``package``: where it sits)."""
    out: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names if a.name.split(".")[0] == root]
        elif isinstance(node, ast.ImportFrom):
            name = "." * node.level + (node.module or "")
            base = importlib.util.resolve_name(name, package) if node.level else (node.module or "")
            if base.split(".")[0] == root:
                out += [base, *(f"{base}.{a.name}" for a in node.names)]  # `from . import x` names a module
    return out


@cache
def _package_dir(root: str) -> Path | None:
    """Return the directory of the top-level package ``root`` (found, and imported if need be, by itself only)."""
    spec = importlib.util.find_spec(root)
    return Path(spec.submodule_search_locations[0]) if spec and spec.submodule_search_locations else None


def _module_file(name: str) -> tuple[Path, bool] | None:
    """Return the source file of a module of a package and whether it is a package, found without importing it."""
    root, *parts = name.split(".")
    top = _package_dir(root)
    if top is None:
        return None
    base = top.joinpath(*parts)
    if (base / "__init__.py").is_file():
        return base / "__init__.py", True
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py"), False
    return None  # `from .models import FOGM`: a name, not a module


@cache
def module_closure(name: str) -> tuple[str, ...]:
    """Return the modules of ``name``'s top-level package that it imports, directly or not, itself included.

    Read from their source files, none of them imported.
    """
    root = name.split(".")[0]
    seen: set[str] = set()
    todo = [name]
    while todo:
        mod = todo.pop()
        found = _module_file(mod) if mod not in seen and mod.split(".")[0] == root else None
        if found is None:
            continue
        seen.add(mod)
        path, is_package = found
        todo += _imported(_import_statements(path.read_text()), mod if is_package else mod.rpartition(".")[0], root)
    return tuple(sorted(seen))


def source_key(*modules: str) -> str:
    """Return the SHA-256 of the named modules' code and of the numerical libraries' versions.

    The source of the named modules and of every ``tropobound`` module they import, and the versions of the numerical
    libraries.
    """
    h = hashlib.sha256(CACHE_FORMAT.encode())
    for name in ("numpy", "scipy", "matplotlib"):  # read from the installed metadata, not by importing them
        h.update(f"{name}={importlib.metadata.version(name)};".encode())
    for name in sorted({m for mod in modules for m in module_closure(mod)}):
        h.update(name.encode() + b"\0" + _module_file(name)[0].read_bytes())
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
    elif isinstance(v, BaseModel):  # a typed configuration section
        h.update(f"M{type(v).__qualname__};".encode())
        _feed(h, v.model_dump(mode="json"))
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


class Memo:
    """``func``'s entries in ``cache_dir`` one by one, for a caller that computes the misses together.

    ``key(*args)`` names the entry of ``func(*args)`` (its arguments by content and the source of its module and
    of ``depends``, as :func:`memoize` keys them); ``get(key)`` returns ``(hit, value)``; ``put(key, value)`` stores
    it. A vectorised computation looks its items up, computes the misses in one call and puts each.
    """

    def __init__(self, func: Callable, cache_dir: str | Path, depends: tuple[str, ...] = ()) -> None:
        """Open the store; :attr:`usable` is False when its key file cannot be trusted (nothing is cached)."""
        self.func, self.store = func, _Store(cache_dir)
        self.usable = self.store.secret is not None
        self.code = source_key(func.__module__, *depends) if self.usable else ""

    def key(self, *args: Any, **kwargs: Any) -> str:
        """Return the entry's name for ``func(*args, **kwargs)``."""
        return hashlib.sha256(f"{self.code}:{_argument_hash(self.func, args, kwargs)}".encode()).hexdigest()

    def get(self, key: str) -> tuple[bool, Any]:
        """Return ``(True, value)`` for a checked entry, ``(False, None)`` otherwise."""
        return self.store.load(key) if self.usable else (False, None)

    def put(self, key: str, value: Any) -> None:
        """Store ``value`` under ``key``."""
        if self.usable:
            self.store.save(key, value)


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
    memo = Memo(func, cache_dir, depends)
    if not memo.usable:
        return func

    def call(*args: Any, **kwargs: Any) -> Any:
        key = memo.key(*args, **kwargs)
        hit, value = memo.get(key)
        if hit:
            return value
        value = func(*args, **kwargs)
        memo.put(key, value)
        return value

    return call


# -- whole jobs ---------------------------------------------------------------------------------------

#: The line Snakemake's ``script:`` directive ends its preamble with; the rule's own script follows it.
_PREAMBLE_END = "######## snakemake preamble end #########"
#: Inputs larger than this in total are not hashed for a job's reuse (the job runs), MiB.
REUSE_MAX_INPUT_MB = 1024.0
#: A netCDF input up to this size is keyed by its content (:func:`_netcdf_digest`), a larger one by its bytes
#: (faster to hash; a large file is an input the run reads, not one it writes again), MiB.
CONTENT_DIGEST_MAX_MB = 16.0


def _tree_files(path: Path) -> list[tuple[str, Path]]:
    """Return ``(relative name, path)`` of a file (name ``""``) or of every file under a directory, sorted."""
    if path.is_dir():
        return sorted((p.relative_to(path).as_posix(), p) for p in path.rglob("*") if p.is_file())
    return [("", path)]


def _job_key(job: Any, script: str) -> str | None:
    """Return the key of a Snakemake job: its rule, wildcards, params, script and its modules, and its inputs.

    None when the inputs exceed :data:`REUSE_MAX_INPUT_MB` or a param is not data.
    """
    files = [(str(i), rel, p, p.stat().st_size) for i in job.input for rel, p in _tree_files(Path(i))]
    if sum(size for *_, size in files) > REUSE_MAX_INPUT_MB * 2**20:
        return None
    h = hashlib.sha256(f"{CACHE_FORMAT};job;{job.rule};".encode())
    body = script.split(_PREAMBLE_END, 1)[-1]
    modules = _imported(_import_statements(body), "tropobound", "tropobound")
    h.update(source_key(*modules).encode() + body.encode())
    try:
        _feed(h, (dict(job.wildcards.items()), dict(job.params.items())))
    except TypeError:
        return None
    for name, rel, path, size in files:
        _feed(h, (name, rel))
        by_content = path.suffix == ".nc" and size <= CONTENT_DIGEST_MAX_MB * 2**20
        h.update(_netcdf_digest(path) if by_content else _file_digest(path))
    return h.hexdigest()


def _file_digest(path: Path) -> bytes:
    """Return the SHA-256 of a file's bytes."""
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").digest()


def _netcdf_digest(path: Path) -> bytes:
    """Return the SHA-256 of a netCDF file's content: dimensions, variables (raw values), attributes, groups.

    Not its bytes, and not the CF ``history`` attribute: a file written again
    from the same data differs in the time its history line records (and in
    HDF5's own layout), not in what a job reads from it.
    """
    import netCDF4

    h = hashlib.sha256()

    def attrs(obj) -> None:
        for k in sorted(a for a in obj.ncattrs() if a != "history"):
            _feed(h, (k, np.asarray(obj.getncattr(k))))

    def walk(group) -> None:
        attrs(group)
        _feed(h, [(d, len(group.dimensions[d])) for d in sorted(group.dimensions)])
        for name in sorted(group.variables):
            v = group.variables[name]
            v.set_auto_maskandscale(False)
            _feed(h, (name, str(v.dtype), v.dimensions))
            attrs(v)
            _feed(h, np.asarray(v[...]))
        for name in sorted(group.groups):
            _feed(h, name)
            walk(group.groups[name])

    with netCDF4.Dataset(path) as nc:
        walk(nc)
    return h.digest()


def _restore(outputs: list, value: list) -> None:
    """Write a stored job's outputs: each ``(path, [(relative name, bytes), ...])``, directories created."""
    for out, (path, files) in zip(outputs, value, strict=True):
        if str(out) != path:
            raise ValueError(f"entry is for {path!r}, not {out!r}")
        for rel, data in files:
            if rel and (Path(rel).is_absolute() or ".." in Path(rel).parts):
                raise ValueError(f"entry names {rel!r} outside {path}")
            target = Path(path) / rel if rel else Path(path)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        if not files:  # an empty output directory
            Path(path).mkdir(parents=True, exist_ok=True)


def reuse_outputs(job: Any, run: Callable[[], None], cache_dir: str | Path | None) -> bool:
    """Run a workflow job, or write the outputs an identical earlier job stored; True when reused.

    Snakemake reruns every job downstream of a rerun one, even when what it
    reads came out byte for byte the same. This keys the job (``job``: the
    ``snakemake`` object of a ``script:``) on its rule, wildcards and params,
    on its script and the source of the ``tropobound`` modules the script
    imports (:func:`module_closure`), and on every input file (each file of
    an input directory): a netCDF file up to :data:`CONTENT_DIGEST_MAX_MB`
    by its content (:func:`_netcdf_digest`), any other by its bytes. When the cache holds that key, the
    outputs are written from it and ``run`` is not called (the script keeps
    its heavy imports inside ``run``, so a reused job costs a fraction of a
    second). Otherwise ``run()`` makes the outputs, which are then stored.
    The key covers the declared inputs only, as Snakemake's own rerun rules
    do: a script must read nothing else. Reuse is off with ``cache_dir``
    empty, and for inputs over :data:`REUSE_MAX_INPUT_MB`. A reused job's log
    says so.
    """
    store = _Store(cache_dir) if cache_dir else None
    key = _job_key(job, Path(run.__code__.co_filename).read_text()) if store and store.secret else None
    hit, value = store.load(key) if key else (False, None)
    if hit:
        try:
            _restore(list(job.output), value)
        except (OSError, ValueError) as exc:
            log.warning("cache entry %s of %s could not be restored (%s): the job runs", key, job.rule, exc)
        else:
            for path in job.log:
                Path(path).write_text(f"{job.rule}: inputs, settings and code unchanged; reused entry {key}\n")
            return True
    run()
    if key:
        outputs = [(str(o), [(rel, p.read_bytes()) for rel, p in _tree_files(Path(o))]) for o in job.output]
        store.save(key, outputs)
    return False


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
