"""Many Snakemake dry runs of one finished run, in one process (Snakemake's API): the jobs each would run.

Run as ``python snakemake_dry_runs.py RUN_DIR SNAKEFILE REQUESTS.json RESULT.json``. Each request is
``{"name": ..., "configfiles": [...], "config": {...}, "forcerun": [rules], "forceall": bool}``; the result maps each
name to the sorted rules of the jobs the dry run plans (``"all"`` left out), or to ``"error: ..."``
when Snakemake refuses the configuration. A DAG costs a fifth of a second here, against two for a
``snakemake -n`` process, so that a test can dry-run every key of the schema.
"""

from __future__ import annotations

import io
import json
import logging
import sys
from pathlib import Path

from snakemake.api import SnakemakeApi
from snakemake.settings.types import ConfigSettings, DAGSettings, OutputSettings, ResourceSettings


def planned(text: str) -> list[str]:
    """Rule names of the "Job stats" table of a dry run's log; empty when nothing is to be done."""
    if "Job stats" not in text:
        return []
    table = text.split("Job stats")[1].split("total")[0]
    return sorted({line.split()[0] for line in table.splitlines()[3:] if line.strip()} - {"all"})


def dry_run(run_dir: Path, snakefile: Path, request: dict) -> list[str] | str:
    """The rules a dry run of ``request`` in ``run_dir`` would run, or ``"error: ..."``."""
    log = io.StringIO()
    handler = logging.StreamHandler(log)
    loggers = [logging.getLogger(n) for n in ("snakemake", "snakemake.logging")]
    try:
        with SnakemakeApi(OutputSettings(dryrun=True, quiet=None)) as api:
            for lg in loggers:
                lg.addHandler(handler)
            workflow = api.workflow(
                resource_settings=ResourceSettings(cores=1),
                config_settings=ConfigSettings(
                    configfiles=[Path(p) for p in request.get("configfiles", [])], config=request.get("config", {})
                ),
                snakefile=snakefile,
                workdir=run_dir,
            )
            dag = workflow.dag(
                DAGSettings(forcerun=set(request.get("forcerun", [])), forceall=bool(request.get("forceall")))
            )
            dag.execute_workflow(executor="dryrun")
    except Exception as exc:  # noqa: BLE001 - a refused configuration is a result here
        return f"error: {type(exc).__name__}: {exc}"
    finally:
        for lg in loggers:
            lg.removeHandler(handler)
    return planned(log.getvalue())


def main() -> None:
    run_dir, snakefile, requests, result = (Path(a) for a in sys.argv[1:5])
    out = {r["name"]: dry_run(run_dir, snakefile, r) for r in json.loads(requests.read_text())}
    result.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
