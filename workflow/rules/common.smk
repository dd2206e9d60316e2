# Snakemake glue of the rules. What the rules ask of the configuration (the runs, their inputs,
# stations, batches, resources, targets and the keys each rule reads) is the package's plan,
# `PLAN` (tropobound.plan.Plan, tested without Snakemake in tests/unit/plan/test_plan.py); here are only
# the parts that need Snakemake: its error type, its logger, the `workflow` object.

import re

from snakemake.logging import logger

from tropobound.config import check_config
from tropobound.datasets import cache_dir
from tropobound.errors import ConfigError
from tropobound.plan import Plan
from tropobound.runs import RunDirectoryError, lock_run_directory, replace_earlier_run, write_record

# Software of every rule (see the file); relative to workflow/rules/.
CONDA_ENV = "../envs/tropobound.yaml"

# the GPT2w grid when ztd.gpt2w_grid is empty: the gpt-grids example data set, where the data cache holds it
CACHED_GPT2W = cache_dir() / "gpt-grids" / "gpt2_5w.grd"

PLAN = Plan(config, error=WorkflowError, shared_gpt2w=CACHED_GPT2W)


wildcard_constraints:
    run="(" + "|".join(re.escape(v) for v in PLAN.run_values()) + ")",
    batch=r"\d{5}",
    group=r"\d{5}",


_RUN_LOCK = []  # the open lock file of this run, held until the process exits


def check_settings():
    """Refuse inconsistent settings and bad station ids before any job runs, log the warnings, and take the
    run directory (tropobound.runs.lock_run_directory; not in a dry run or a job's own process)."""
    try:
        warnings = check_config(config)
    except ConfigError as exc:
        raise WorkflowError(str(exc))
    for w in warnings:
        logger.warning(w)
    if workflow.is_main_process and not workflow.dryrun and not _RUN_LOCK:
        try:
            handle, stale = lock_run_directory(".")
        except RunDirectoryError as exc:
            raise WorkflowError(str(exc))
        _RUN_LOCK.append(handle)
        for lock in stale:
            logger.warning(f"removed the stale Snakemake lock {lock} of a run that did not end (killed?)")
    PLAN.stations()


def _cores():
    """The cores a local run schedules on (`--cores`), or 1 where jobs are submitted (a cluster executor) or run
    inside a submitted job. There the rule's threads are evaluated twice, on the submitting host (what `sbatch`
    is given) and again on the job's node (what the job asks `srun` for), and must agree whatever either host
    has: a cluster sets them with `--set-threads` (profiles/slurm), which reaches both. `snakemake --report`
    gives no --cores: 1."""
    if workflow.non_local_exec or workflow.remote_exec:
        return 1
    try:
        return workflow.cores
    except WorkflowError:
        return 1


def branch_threads(wildcards):
    """Threads of `verify` and of `report_figures`, which run side by side after the fit: half the cores."""
    return max(1, _cores() // 2)


def all_threads(wildcards):
    """Threads of `report`, the last job: every core."""
    return max(1, _cores())


def start_run():
    """When jobs are about to run (`onstart`): replace an earlier run on other data (tropobound.runs). Not in a
    dry run, a report or a run with nothing to do."""
    replaced = replace_earlier_run(config, ".", keep=(config["cache"]["dir"], "results/imu"))
    if replaced:
        logger.warning(replaced)


def record_run():
    """When the run has succeeded (`onsuccess`): record what it was made from (tropobound.runs), so that a
    failed run leaves no output of its own."""
    write_record(config, workflow.main_snakefile)


def figure_category(wildcards):
    """The report category of a figure: what kind of figure it is (tropobound.report.assemble.FIGURE_KINDS)."""
    from tropobound.report.assemble import figure_category as category

    return category(wildcards.name)


def figure_labels(wildcards, output):
    """A figure's labels in Snakemake's report: what it shows, its run and the stations on it."""
    from tropobound.report.assemble import figure_labels as labels

    return labels(output.figures, wildcards.name)
