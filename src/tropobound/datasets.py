"""Example data sets by name, fetched with their checksums (pooch), as MetPy's and scipy's data sets are.

Each data set of ``data/datasets.toml`` lists its files with their upstream address at a fixed commit, their
SHA-256 and their size. :func:`fetch` downloads the files missing from the cache, refuses any whose SHA-256 differs
(nothing is kept of it) and returns the data set's folder. A download stops, keeping nothing, as soon as it passes
the file's size or its deadline, ``$TROPOBOUND_DATA_TIMEOUT`` (s, 30: also the wait for any one read) plus the size
at ``$TROPOBOUND_DATA_MIN_RATE`` (kB/s, 20), so that a server that streams without end cannot fill the disk and
one that drips cannot hold the fetch open (the deadline is checked as each read returns, and a read waits at most
the timeout: a fetch ends within its deadline plus one timeout). The cache is ``$TROPOBOUND_DATA``, or the user's cache
(``pooch.os_cache("tropobound")``); ``$TROPOBOUND_DATA_URL``, a mirror laid out as ``URL/NAME/FILE``, replaces
the upstream addresses (a site without access to GitHub, or the tests' local server).

Configurations name a data set's files as ``dataset:NAME/PATTERN`` (:func:`resolve`), never a folder beside
the clone.
"""

from __future__ import annotations

import fnmatch
import hashlib
import os
import shutil
import time
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from tropobound.errors import ConfigError, InputError

__all__ = [
    "DATASETS",
    "BoundedDownload",
    "Dataset",
    "DownloadStopped",
    "cache_dir",
    "downloader",
    "fetch",
    "from_copy",
    "is_filled",
    "resolve",
    "PREFIX",
]

#: A configuration path in a data set: ``dataset:NAME/PATTERN``.
PREFIX = "dataset:"
CACHE_ENV, MIRROR_ENV = "TROPOBOUND_DATA", "TROPOBOUND_DATA_URL"
TIMEOUT_ENV, RATE_ENV = "TROPOBOUND_DATA_TIMEOUT", "TROPOBOUND_DATA_MIN_RATE"
#: The defaults of ``$TROPOBOUND_DATA_TIMEOUT`` (s) and ``$TROPOBOUND_DATA_MIN_RATE`` (kB/s).
TIMEOUT_S, MIN_RATE_KB_S = 30.0, 20.0


@dataclass(frozen=True)
class Dataset:
    """One example data set: its files (name to SHA-256 and to size, bytes), their address and the files shipped."""

    name: str
    title: str
    license: str
    cite: str
    url: str
    files: dict[str, str]
    sizes: dict[str, int]
    bundled: dict[str, str]

    def upstream(self, file: str) -> str:
        """Return the address of ``file``: the mirror's (``$TROPOBOUND_DATA_URL``), else the upstream one."""
        mirror = os.environ.get(MIRROR_ENV, "").rstrip("/")
        return f"{mirror}/{self.name}/{file}" if mirror else self.url.format(file=file)


def _load() -> dict[str, Dataset]:
    table = tomllib.loads(resources.files("tropobound").joinpath("data/datasets.toml").read_text())
    out = {}
    for name, d in table.items():
        entries = d.pop("files")
        out[name] = Dataset(
            name=name,
            bundled=d.pop("bundled", {}),
            files={f: e["sha256"] for f, e in entries.items()},
            sizes={f: e["size"] for f, e in entries.items()},
            **d,
        )
    return out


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
    """Copy the files shipped with the package into the data set where the cache's copy is absent or differs."""
    import pooch

    for file, packaged in ds.bundled.items():
        target = folder / file
        with resources.as_file(resources.files("tropobound").joinpath("data", packaged)) as src:
            if not target.is_file() or pooch.file_hash(str(target)) != pooch.file_hash(str(src)):
                part = target.with_name(f".{file}.part")
                shutil.copyfile(src, part)
                part.replace(target)


class DownloadStopped(RuntimeError):
    """A download stopped by its bounds (size, deadline) or refused for its checksum; nothing of it is kept."""

    def __init__(self, message: str, checksum: bool = False) -> None:
        super().__init__(message)
        self.checksum = checksum


def _setting(env: str, default: float) -> float:
    raw = os.environ.get(env, "")
    try:
        value = float(raw) if raw else default
    except ValueError:
        raise ConfigError(f"${env}", f"{raw!r} is not a number") from None
    if not value > 0 or value == float("inf"):
        raise ConfigError(f"${env}", f"{raw!r} must be a positive finite number")
    return value


@dataclass(frozen=True)
class BoundedDownload:
    """A pooch downloader that stops at the file's size and deadline and checks the SHA-256 as it streams.

    Parameters
    ----------
    size : int
        The registry's size of the file, bytes: a download that passes it stops.
    sha256 : str
        The registry's SHA-256: a complete download that differs is refused.
    timeout_s : float
        The wait for the connection and for each read, s.
    deadline_s : float
        The whole download's limit, s, from the request.
    """

    size: int
    sha256: str
    timeout_s: float
    deadline_s: float

    def __call__(self, url: str, output_file: str, pooch_obj: object) -> None:
        """Download ``url`` into ``output_file`` (pooch's temporary file, which it removes on an error)."""
        import requests

        end = time.monotonic() + self.deadline_s
        identity = {"Accept-Encoding": "identity"}  # the registry's size is the file's, not a compressed stream's
        with requests.get(url, stream=True, timeout=self.timeout_s, headers=identity) as resp:
            resp.raise_for_status()
            declared = int(resp.headers.get("Content-Length") or 0)
            if declared > self.size:
                raise DownloadStopped(f"the server declares {declared} bytes, the registry's size is {self.size}")
            with open(output_file, "wb") as out:
                digest = self._stream(resp.raw, out, end)
        if digest != self.sha256:
            raise DownloadStopped(f"SHA-256 {digest}, not the registry's {self.sha256}", checksum=True)

    def _stream(self, raw, out, end: float) -> str:
        """Copy ``raw`` to ``out`` up to the size and the monotonic time ``end``; return the bytes' SHA-256."""
        digest, got = hashlib.sha256(), 0
        while chunk := raw.read1(1 << 16, decode_content=True):  # what one read gives: a drip is seen at each byte
            got += len(chunk)
            if got > self.size:
                raise DownloadStopped(f"passed the registry's size, {self.size} bytes")
            if time.monotonic() > end:
                raise DownloadStopped(
                    f"ran past its deadline of {self.deadline_s:.1f} s with {got} of {self.size} bytes "
                    f"(${TIMEOUT_ENV} plus the size at ${RATE_ENV})"
                )
            digest.update(chunk)
            out.write(chunk)
        return digest.hexdigest()


def downloader(ds: Dataset, file: str) -> BoundedDownload:
    """Return the bounded downloader of ``file`` of ``ds``, with the deadline its size and the settings give."""
    timeout, rate = _setting(TIMEOUT_ENV, TIMEOUT_S), _setting(RATE_ENV, MIN_RATE_KB_S)
    size = ds.sizes[file]
    return BoundedDownload(size=size, sha256=ds.files[file], timeout_s=timeout, deadline_s=timeout + size / 1e3 / rate)


def fetch(name: str) -> Path:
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
    bounded = {file: downloader(ds, file) for file in ds.files}
    for file in sorted(ds.files):
        try:
            store.fetch(file, downloader=bounded[file])
        except DownloadStopped as exc:  # pooch removes its temporary file
            why = "refused, not kept" if exc.checksum else "stopped, not kept"
            raise InputError(ds.upstream(file), f"data set {name}: {file} {why}: {exc}") from exc
        except Exception as exc:  # network, HTTP status, file system
            raise InputError(ds.upstream(file), f"data set {name}: {file} could not be fetched: {exc}") from exc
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
