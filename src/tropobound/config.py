"""Checks of the configuration beyond its schema, made before any job runs.

The JSON schema (``tropobound/data/config.schema.json``, linked from
``workflow/schemas/``) types every key and holds its default; :func:`settings`
fills it in for the library, as the workflow's ``validate`` does. What it
cannot say is how keys relate: ``T2`` must exceed
``T1``, a grid's ends must be in order, a fixed correlation time must be
given. :func:`check_config` refuses such settings with a
:class:`~tropobound.errors.ConfigError` naming the key, so a run never
computes every PSD and then fails on a setting it could have refused at once.
"""

from __future__ import annotations

import copy
import math
import os
import stat
import typing
from collections.abc import Mapping
from pathlib import Path

from .config_types import BoundGroupsSection, section
from .errors import ConfigError

__all__ = [
    "DEFAULT_SEASONS",
    "GROUP_BY",
    "group_settings",
    "MIN_WINDOW_SAMPLES",
    "SCHEMA",
    "settings",
    "check_config",
    "check_retired",
    "check_path",
    "check_scheduler",
    "check_window",
    "outside_run_dir",
    "outside_links",
    "clear_stale_snakemake_locks",
]

#: Fewest samples the Langel window's flat part (T1) may span: below that Eq. 13 resolves nothing.
MIN_WINDOW_SAMPLES = 4

#: The configuration's JSON schema, shipped with the package; the workflow validates against it too.
SCHEMA = Path(__file__).resolve().parent / "data" / "config.schema.json"


#: Keys an earlier release had, with what replaced them (a config that still sets one is refused with this).
RETIRED_KEYS = {
    ("bound", "inflation"): "replaced by bound.coverage (a stated probability, calibrated on held-out stations) "
    "and bound.margin_db (a fixed margin in dB): cross_validated is bound.coverage, none is bound.coverage: null, "
    "a number of dB is bound.margin_db",
    ("imu", "bound", "inflation"): "replaced by imu.bound.coverage and imu.bound.margin_db (as bound.inflation)",
    ("coverage", "folds"): "the calibration leaves one station (or station-year) out at a time; remove the key",
    ("coverage", "seed"): "the calibration leaves one station (or station-year) out at a time; remove the key",
}


def check_retired(config: Mapping) -> None:
    """Refuse a key of an earlier release (:data:`RETIRED_KEYS`), saying what replaced it."""
    for path, why in RETIRED_KEYS.items():
        node = config
        for k in path:
            node = node.get(k) if isinstance(node, Mapping) else None
            if node is None:
                break
        else:
            raise ConfigError(".".join(path), f"is no longer a setting: {why}")


def _merge(base: dict, over: Mapping) -> dict:
    for k, v in over.items():
        base[k] = _merge(dict(base.get(k) or {}), v) if isinstance(v, Mapping) and k in base else copy.deepcopy(v)
    return base


def settings(overrides: Mapping | None = None) -> dict:
    """Return the workflow's configuration with ``overrides`` (the keys of ``config/config.yaml``, nested).

    Validated against :data:`SCHEMA` with every default filled in, then :func:`check_config`.

    Raises
    ------
    ConfigError
        A key the schema refuses (unknown, wrong type or range) or an inconsistent setting.
    """
    import json

    import jsonschema
    from snakemake.utils import validate

    cfg = _merge({}, overrides or {})
    check_retired(cfg)
    schema = json.loads(SCHEMA.read_text())
    error = jsonschema.exceptions.best_match(jsonschema.validators.validator_for(schema)(schema).iter_errors(cfg))
    if error is not None:
        raise ConfigError(".".join(map(str, error.absolute_path)) or "config", error.message)
    validate(cfg, str(SCHEMA), set_default=True)  # the workflow's own filling of defaults
    check_config(cfg)
    return cfg


def check_window(T1: float, T2: float, dt: float | None = None, where: str = "window") -> None:
    """Refuse a window the data cannot support.

    ``T2 <= T1``, an infinite window and, with a sample interval ``dt`` (s), a window of fewer than a few samples.
    """
    for name, value in (("T1_s", T1), ("T2_s", T2)):
        if not math.isfinite(value):
            raise ConfigError(f"{where}.{name}", f"{value!r} is not a finite number of seconds (Eq. 11-12 window)")
    if not T2 > T1:
        raise ConfigError(
            f"{where}.T2_s", f"T2 = {T2:g} s must exceed T1 = {T1:g} s (Eq. 11-12: the taper runs from T1 to T2)"
        )
    if dt is not None and T1 < MIN_WINDOW_SAMPLES * dt:
        raise ConfigError(
            f"{where}.T1_s",
            f"T1 = {T1:g} s spans fewer than {MIN_WINDOW_SAMPLES} samples of "
            f"{dt:g} s; the window resolves no correlation (use at least "
            f"{MIN_WINDOW_SAMPLES * dt:g} s)",
        )


def _check_grid(grid: Mapping, key: str) -> None:
    for end in ("min_s", "max_s"):
        if not math.isfinite(float(grid[end])):
            raise ConfigError(f"{key}.{end}", f"{grid[end]!r} is not a finite number of seconds")
    if not float(grid["min_s"]) < float(grid["max_s"]):
        raise ConfigError(key, f"min_s = {grid['min_s']:g} must be below max_s = {grid['max_s']:g}")


#: Special files a configured path may not name: opening one blocks (a FIFO) or reads a device.
_SPECIAL = {
    stat.S_IFIFO: "a FIFO (named pipe)",
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
    stat.S_IFSOCK: "a socket",
}


def check_path(path: str, key: str) -> str:
    """Refuse a configured path that is not a plain file name, before anything opens it.

    A path Snakemake would read as a pattern (braces), that holds control characters, or that names a special file
    (FIFO, device, socket).
    """
    if any(c in str(path) for c in "{}") or any(ord(c) < 32 for c in str(path)):
        raise ConfigError(
            key,
            f"path {str(path)!r} holds braces or control characters, which Snakemake would "
            "take for wildcards; rename the file",
        )
    try:
        kind = _SPECIAL.get(stat.S_IFMT(os.stat(path).st_mode)) if str(path) else None
    except OSError:  # absent (or unreadable): the reader says so, naming the file
        kind = None
    if kind:
        raise ConfigError(key, f"{str(path)!r} is {kind}, not a regular file: give the file itself")
    return str(path)


def outside_run_dir(path: str, run_dir: str | os.PathLike = ".") -> bool:
    """Return True if ``path`` (relative paths taken from ``run_dir``) lies outside ``run_dir``."""
    base = os.path.realpath(run_dir)
    full = os.path.realpath(os.path.join(base, path))
    return os.path.commonpath([base, full]) != base


def outside_links(run_dir: str | os.PathLike, dirs: tuple[str, ...]) -> list[tuple[str, str]]:
    """Symbolic links under ``dirs`` of ``run_dir`` (the run's outputs, logs, benchmarks) that resolve outside it.

    A job writing its output, log or benchmark file there would write through them. ``(link, target)``.
    """
    base = Path(os.path.realpath(run_dir))
    out = []
    for d in dirs:
        root = base / d
        if not root.exists() and not root.is_symlink():
            continue
        for p in [root, *root.rglob("*")] if root.is_dir() and not root.is_symlink() else [root]:
            if p.is_symlink() and outside_run_dir(os.path.realpath(p), base):
                out.append((str(p.relative_to(base)), os.path.realpath(p)))
    return out


def clear_stale_snakemake_locks(run_dir: str | os.PathLike) -> list[str]:
    """Remove Snakemake's own lock files of ``run_dir`` (``.snakemake/locks``).

    Call only while holding the run directory's lock, when no other run can be working there (they are a killed run's).
    Returns them.
    """
    locks = Path(run_dir) / ".snakemake" / "locks"
    removed = []
    for f in sorted(locks.glob("*.lock")) if locks.is_dir() else []:
        f.unlink()
        removed.append(str(f))
    return removed


def _check_groups(groups: Mapping | None) -> None:
    """``bound.groups``: increasing latitude edges, a column for ``by: column``, each month in one season."""
    if not groups:
        return
    edges = groups.get("edges")
    if edges is not None and not all(a < b for a, b in zip(edges, edges[1:])):
        raise ConfigError("bound.groups.edges", f"latitude edges must increase, got {list(edges)}")
    if groups["by"] == "column" and not groups.get("column"):
        raise ConfigError("bound.groups.column", "by: column needs column, a station coordinate of the residual file")
    months = [m for ms in (groups.get("seasons") or {}).values() for m in ms]
    if len(months) != len(set(months)):
        raise ConfigError("bound.groups.seasons", f"a month is in two seasons: {groups['seasons']}")


def check_config(config: Mapping) -> list[str]:
    """Refuse inconsistent settings of a validated configuration; return warnings.

    Raises
    ------
    ConfigError
        ``window.T2_s <= window.T1_s``; a window of fewer than
        :data:`MIN_WINDOW_SAMPLES` samples of the synthetic default's interval;
        a tau grid whose ``min_s`` is not below ``max_s`` (``bound`` and
        ``imu.bound``); ``tau_criterion: fixed`` without ``tau_s``, or
        ``tau_s`` with another criterion (it would be ignored).

    Returns
    -------
    list of str
        Warnings: a ``cache.dir`` outside the run directory.
    """
    for key, value in (
        ("residuals", config["residuals"]),
        ("ztd.stations_csv", config["ztd"]["stations_csv"]),
        ("ztd.gpt2w_grid", config["ztd"]["gpt2w_grid"]),
        ("cache.dir", config["cache"]["dir"]),
    ):
        check_path(value, key)
    w = config["window"]
    synthetic = not config["residuals"] and not config["ztd"]["files"]
    dt = float(config["synthetic"]["sample_interval_s"]) if synthetic else None
    check_window(float(w["T1_s"]), float(w["T2_s"]), dt)
    b = config["bound"]
    _check_grid(b["tau_grid"], "bound.tau_grid")
    if b["tau_criterion"] == "fixed" and b.get("tau_s") is None:
        raise ConfigError("bound.tau_s", "tau_criterion 'fixed' needs tau_s (the correlation time, s)")
    if b["tau_criterion"] != "fixed" and b.get("tau_s") is not None:
        raise ConfigError(
            "bound.tau_s",
            f"tau_s is set but tau_criterion is {b['tau_criterion']!r}, which "
            "chooses tau itself; set tau_criterion: fixed or remove tau_s",
        )
    _check_groups(b.get("groups"))
    _check_grid(config["imu"]["bound"]["tau_grid"], "imu.bound.tau_grid")
    if "dask" in config:
        try:
            check_scheduler(config["dask"]["scheduler"])
        except ValueError as exc:
            raise ConfigError("dask.scheduler", str(exc)) from exc
    warnings = []
    cache = config["cache"]
    if cache["enabled"] and outside_run_dir(cache["dir"]):
        warnings.append(
            f"config cache.dir: {cache['dir']!r} is outside the run directory; its entries are "
            "authenticated with a key kept there, readable only by you"
        )
    return warnings


def check_scheduler(scheduler: str) -> str:
    """``"threads"``, or a ``distributed`` address (``tcp://``, ``tls://``, ``inproc://``, ``ucx://``)."""
    s = str(scheduler).strip()
    if s == "threads" or ("://" in s and s.split("://", 1)[0] in ("tcp", "tls", "inproc", "ucx")):
        return s
    raise ValueError(f"dask.scheduler must be 'threads' or a distributed address such as tcp://host:8786, not {s!r}")


#: What stations or segments can be grouped by.
GROUP_BY = typing.get_args(BoundGroupsSection.model_fields["by"].annotation)

#: Meteorological seasons (months) of ``by: season`` unless ``seasons`` is given.
DEFAULT_SEASONS = BoundGroupsSection.model_fields["seasons"].default


def group_settings(cfg: Mapping | None) -> BoundGroupsSection | None:
    """Return ``bound.groups``, typed, its defaults filled (None: no groups)."""
    return section("bound.groups", cfg) if cfg else None
