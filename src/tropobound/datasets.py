"""Example data sets by name, fetched with their checksums (pooch), as MetPy's and scipy's data sets are.

Each data set of ``data/datasets.toml`` lists its files with their upstream address at a fixed commit and their
SHA-256. :func:`fetch` downloads the files missing from the cache, refuses any whose SHA-256 differs (nothing is
kept of it) and returns the data set's folder. The cache is ``$TROPOBOUND_DATA``, or the user's cache
(``pooch.os_cache("tropobound")``); ``$TROPOBOUND_DATA_URL``, a mirror laid out as ``URL/NAME/FILE``, replaces
the upstream addresses (a site without access to GitHub, or the tests' local server).

Configurations name a data set's files as ``dataset:NAME/PATTERN`` (:func:`resolve`), never a folder beside
the clone.
"""

from __future__ import annotations

import fnmatch
import os
import shutil
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from tropobound.errors import ConfigError, InputError

__all__ = ["DATASETS", "Dataset", "cache_dir", "fetch", "from_copy", "is_filled", "resolve", "PREFIX"]

#: A configuration path in a data set: ``dataset:NAME/PATTERN``.
PREFIX = "dataset:"
CACHE_ENV, MIRROR_ENV = "TROPOBOUND_DATA", "TROPOBOUND_DATA_URL"


@dataclass(frozen=True)
class Dataset:
    """One example data set: its files (name to SHA-256), their upstream address and the files shipped with it."""

    name: str
    title: str
    license: str
    cite: str
    url: str
    files: dict[str, str]
    bundled: dict[str, str]

    def upstream(self, file: str) -> str:
        """Return the address of ``file``: the mirror's (``$TROPOBOUND_DATA_URL``), else the upstream one."""
        mirror = os.environ.get(MIRROR_ENV, "").rstrip("/")
        return f"{mirror}/{self.name}/{file}" if mirror else self.url.format(file=file)


def _load() -> dict[str, Dataset]:
    table = tomllib.loads(resources.files("tropobound").joinpath("data/datasets.toml").read_text())
    return {name: Dataset(name=name, bundled=d.pop("bundled", {}), **d) for name, d in table.items()}


#: The registry, by name.
DATASETS: dict[str, Dataset] = _load()


def cache_dir() -> Path:
    """Return the data cache: ``$TROPOBOUND_DATA``, else the user's cache folder for tropobound."""
    import pooch

    return Path(os.environ.get(CACHE_ENV) or pooch.os_cache("tropobound")).expanduser()


def _dataset(name: str) -> Dataset:
    if name not in DATASETS:
        raise ConfigError(
            f"{PREFIX}{name}", f"no such example data set; the data sets are {', '.join(sorted(DATASETS))}"
        )
    return DATASETS[name]


def _copy_bundled(ds: Dataset, folder: Path) -> None:
    for file, packaged in ds.bundled.items():
        target = folder / file
        if not target.exists():
            with resources.as_file(resources.files("tropobound").joinpath("data", packaged)) as src:
                shutil.copyfile(src, target)


def fetch(name: str, progress: bool = False) -> Path:
    """Fetch data set ``name`` into the cache (only the files missing or changed) and return its folder.

    Raises
    ------
    InputError
        A file could not be fetched, or its SHA-256 is not the registry's (the download is not kept).
    """
    import pooch

    ds = _dataset(name)
    folder = cache_dir() / name
    store = pooch.create(
        path=folder,
        base_url="",
        registry={f: f"sha256:{h}" for f, h in ds.files.items()},
        urls={f: ds.upstream(f) for f in ds.files},
    )
    for file in sorted(ds.files):
        try:
            store.fetch(file, progressbar=progress)
        except ValueError as exc:  # pooch: the SHA-256 differs; it removes the download
            raise InputError(ds.upstream(file), f"data set {name}: {file} refused, not kept: {exc}") from None
        except Exception as exc:  # network, HTTP status, file system
            raise InputError(ds.upstream(file), f"data set {name}: {file} could not be fetched: {exc}") from None
    _copy_bundled(ds, folder)
    return folder


def from_copy(name: str, source: str | os.PathLike) -> Path:
    """Fill the cache with data set ``name`` from a local copy; return the data set's folder.

    For a machine without network: ``source`` holds each file as ``FILE`` or gzipped as ``FILE.gz``. Each file
    is taken only if its SHA-256 (of the uncompressed bytes) is the registry's.

    Raises
    ------
    InputError
        A file is absent from ``source``, or its SHA-256 differs (it is not kept).
    """
    import gzip

    import pooch

    ds, source = _dataset(name), Path(source)
    folder = cache_dir() / name
    folder.mkdir(parents=True, exist_ok=True)
    for file, sha in sorted(ds.files.items()):
        target = folder / file
        if target.is_file() and pooch.file_hash(str(target)) == sha:
            continue
        plain, packed = source / file, source / f"{file}.gz"
        if not (plain.is_file() or packed.is_file()):
            raise InputError(source, f"data set {name}: {file} (or {file}.gz) is not in this folder")
        part = target.with_name(f".{file}.part")
        with gzip.open(packed) if not plain.is_file() else open(plain, "rb") as src, open(part, "wb") as out:
            shutil.copyfileobj(src, out)
        got = pooch.file_hash(str(part))
        if got != sha:
            part.unlink()
            raise InputError(plain if plain.is_file() else packed, f"data set {name}: SHA-256 {got}, not {sha}")
        part.replace(target)
    _copy_bundled(ds, folder)
    return folder


#: Data set folders this process has seen complete with their registry SHA-256 (a Snakefile is parsed by every job,
#: and each configured path resolves: the files are hashed once a process, not once a path).
_VERIFIED: set[Path] = set()


def is_filled(name: str) -> bool:
    """Whether the cache holds every file of data set ``name`` with its registry SHA-256."""
    import pooch

    ds, folder = _dataset(name), cache_dir() / name
    if folder in _VERIFIED:
        return True
    filled = all((folder / f).is_file() and pooch.file_hash(str(folder / f)) == h for f, h in ds.files.items())
    if filled:
        _VERIFIED.add(folder)
    return filled


def resolve(path: str, fetch_missing: bool = True) -> list[str]:
    """Return the files a configuration path names.

    ``dataset:NAME/PATTERN`` gives the data set's files matching ``PATTERN`` (a glob over the registry and the
    bundled files) in the cache, fetching the data set first unless it is filled; any other path is returned as
    it is, for the caller to glob.
    """
    if not path.startswith(PREFIX):
        return [path]
    name, _, pattern = path[len(PREFIX) :].partition("/")
    ds = _dataset(name)
    names = sorted(f for f in (*ds.files, *ds.bundled) if fnmatch.fnmatchcase(f, pattern or "*"))
    if not names:
        raise ConfigError(path, f"no file of data set {name} matches {pattern!r}")
    folder = cache_dir() / name
    if fetch_missing and not is_filled(name):
        fetch(name)
    elif fetch_missing:
        _copy_bundled(ds, folder)
    return [str(folder / f) for f in names]
