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

import yaml

from tropobound import __version__

__all__ = ["RECORD", "data_source", "read_record", "write_record", "replace_earlier_run", "recorded_arguments"]

#: Where a run directory's record lives (relative to the directory).
RECORD = Path("results") / "run"


def data_source(config: Mapping) -> dict:
    """What a run's residuals come from: the input keys (the synthetic settings when it generates its own)."""
    ztd = config.get("ztd", {}) or {}
    out = {"residuals": config.get("residuals") or "", "variable": config.get("variable", "residual")}
    if ztd.get("files"):
        out["ztd"] = {k: ztd.get(k) for k in ("files", "models", "stations_csv")}
    elif not out["residuals"]:
        out["synthetic"] = dict(config.get("synthetic", {}))
    return out


def read_record(run_dir: str | os.PathLike = ".") -> dict | None:
    """The directory's record: ``{"config": ..., "snakefile": ..., "version": ...}``, or None if it has none."""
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
    """Snakemake arguments that rerun the directory's recorded run: ``--snakefile`` (when the directory has no
    Snakefile of its own) and ``--configfile results/run/config.yaml``, unless ``args`` name their own.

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
