"""The run a directory holds: its record, and one data source per directory.

A run records what it was made from in ``results/run/``: ``config.yaml``, the
whole configuration it ran with (defaults filled in), and ``workflow.json``,
the Snakefile and the tropobound version. The ``tropobound`` command reads
the record, so that ``tropobound rerun STATION`` inside a run made with
``snakemake --directory DIR --config residuals=mine.nc`` reruns that run, on
that data, and never the default fleet.

A directory holds one data source (:func:`data_source`): a run on other data
replaces every output of the earlier one and says so
(:func:`replace_earlier_run`), so that no report or model summary mixes
them. The content-addressed cache (``cache.dir``) is kept: it is keyed by
content and holds nothing of one run that another could mistake for its own.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import IO

import yaml

from tropobound import __version__
from tropobound.config import clear_stale_snakemake_locks, outside_links

__all__ = [
    "RECORD",
    "data_source",
    "read_record",
    "write_record",
    "replace_earlier_run",
    "recorded_arguments",
    "RunDirectoryError",
    "lock_run_directory",
]

#: Where a run directory's record lives (relative to the directory).
RECORD = Path("results") / "run"


def data_source(config: Mapping) -> dict:
    """Return what a run's residuals come from: the input keys (the synthetic settings when it generates its own)."""
    from tropobound.config_types import section

    cfg = section("", config).model_dump(mode="json")
    ztd = cfg["ztd"]
    out = {"residuals": cfg["residuals"], "variable": cfg["variable"]}
    if ztd["files"]:
        out["ztd"] = {k: ztd[k] for k in ("files", "models", "stations_csv")}
    elif not out["residuals"]:
        out["synthetic"] = cfg["synthetic"]
    return out


def read_record(run_dir: str | os.PathLike = ".") -> dict | None:
    """Return the directory's record: ``{"config": ..., "snakefile": ..., "version": ...}``, or None if it has none."""
    d = Path(run_dir) / RECORD
    try:
        config = yaml.safe_load((d / "config.yaml").read_text())
        meta = json.loads((d / "workflow.json").read_text())
    except (OSError, ValueError):
        return None
    return {"config": config, **meta}


def write_record(config: Mapping, snakefile: str | os.PathLike, run_dir: str | os.PathLike = ".") -> None:
    """Record the run's configuration and workflow in ``results/run/`` (written atomically)."""
    from tropobound.io.files import write_text

    d = Path(run_dir) / RECORD
    d.mkdir(parents=True, exist_ok=True)
    header = "# the configuration this directory's run was made with (tropobound writes it; see tropobound.runs)\n"
    write_text(header + yaml.safe_dump(json.loads(json.dumps(dict(config))), sort_keys=False), d / "config.yaml")
    meta = {"snakefile": str(Path(snakefile).resolve()), "version": __version__}
    write_text(json.dumps(meta, indent=2), d / "workflow.json")


def _describe(source: dict) -> str:
    if "ztd" in source:
        return f"ztd.files {source['ztd']['files']}"
    return f"residuals {source['residuals']!r}" if source["residuals"] else "the synthetic default fleet"


def replace_earlier_run(config: Mapping, run_dir: str | os.PathLike = ".", keep: tuple[str, ...] = ()) -> str:
    """Remove the outputs of an earlier run on other data; return what was done, in words ("" if nothing).

    Everything under ``results/`` goes except ``keep`` (paths relative to the
    directory, e.g. the cache) and the record, which the new run rewrites.
    """
    record = read_record(run_dir)
    if record is None or data_source(record["config"]) == data_source(config):
        return ""
    root = Path(run_dir) / "results"
    kept = {(Path(run_dir) / k).resolve() for k in keep} | {(Path(run_dir) / RECORD).resolve()}
    removed = []
    for p in sorted(root.iterdir()):
        if p.resolve() in kept or any(k.is_relative_to(p.resolve()) for k in kept):
            continue
        shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
        removed.append(p.name)
    return (
        f"{Path(run_dir).resolve()} held a run of {_describe(data_source(record['config']))}; this run is of "
        f"{_describe(data_source(config))}, so the earlier run's outputs were removed (results/: "
        f"{', '.join(removed) or 'nothing'}); give each data set its own --directory to keep both"
    )


def recorded_arguments(args: list[str], run_dir: str | os.PathLike = ".", always: bool = False) -> list[str]:
    """Snakemake arguments that rerun the directory's recorded run.

    ``--snakefile`` (when the directory has no Snakefile of its own) and ``--configfile results/run/config.yaml``,
    unless ``args`` name their own.

    ``always``: also when the directory has a Snakefile (a rerun of one station reruns the recorded run);
    otherwise only a run directory without one (a ``--directory`` run) takes the record.
    """
    record = read_record(run_dir)
    own = {"--snakefile", "-s", "--configfile", "--configfiles"}
    has_snakefile = (Path(run_dir) / "Snakefile").exists()
    if record is None or any(a.split("=", 1)[0] in own for a in args) or (has_snakefile and not always):
        return []
    out = [] if has_snakefile else ["--snakefile", record["snakefile"]]
    return [*out, "--configfile", str(RECORD / "config.yaml")]


class RunDirectoryError(RuntimeError):
    """The run directory cannot take this run: another run works in it, or its outputs link outside it."""


#: The run-directory locks this process holds, by lock file: taken again, not waited for.
_HELD_LOCKS: dict[Path, IO] = {}


def lock_run_directory(run_dir: str | os.PathLike = ".") -> tuple[IO, list[str]]:
    """One run at a time in a working directory, told plainly (Snakemake would say "incomplete files").

    Takes an exclusive ``flock`` on ``.snakemake/tropobound.lock``, which the kernel releases when the
    process exits, however it exits: no stale lock to remove by hand. Holding it, no other run is
    working here, so Snakemake's own locks left by a killed run are removed. A process that holds it
    already (the Snakemake API building workflows one after another) gets its handle back.

    Returns
    -------
    handle : file object
        The open lock file: keep it open for the run.
    removed : list of str
        The stale Snakemake locks removed.

    Raises
    ------
    RunDirectoryError
        Another run holds the lock (the message says which), or a link under ``results``, ``logs``,
        ``resources`` or ``.snakemake/log`` points outside the directory (writes would land there).
    """
    import fcntl
    import sys
    import time

    path = Path(run_dir) / ".snakemake" / "tropobound.lock"
    path.parent.mkdir(parents=True, exist_ok=True)
    held = _HELD_LOCKS.get(path.resolve())
    if held is not None and not held.closed:  # this process holds it (workflows built one after another in it)
        return held, []
    fh = open(path, "a+")  # held open for the run
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.seek(0)
        holder = fh.read().strip() or "unknown"
        fh.close()
        raise RunDirectoryError(
            f"another Snakemake run is working in {Path(run_dir).resolve()} ({holder}); wait for it to finish. "
            "Its outputs are being written, not left incomplete: do not use --rerun-incomplete or --unlock."
        ) from None
    _HELD_LOCKS[path.resolve()] = fh
    fh.seek(0)
    fh.truncate()
    fh.write(f"pid {os.getpid()}, started {time.strftime('%Y-%m-%d %H:%M:%S')}: {' '.join(sys.argv)}")
    fh.flush()
    removed = clear_stale_snakemake_locks(run_dir)
    links = outside_links(run_dir, ("results", "logs", "resources", ".snakemake/log"))
    if links:
        raise RunDirectoryError(
            "links in the run directory point outside it, so writes would land there: "
            + ", ".join(f"{a} -> {b}" for a, b in links)
            + "; remove them"
        )
    return fh, removed
