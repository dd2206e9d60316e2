# Helpers shared by the rules: the runs, their input files, station lists and batches.
#
# A run is one residual data set taken to one bound. Starting from residuals (the
# default) there is one run, with outputs under results/. Starting from measured
# zenith delays (config `ztd.files`) there is one run per tropospheric model, with
# outputs under results/{model}/ (the paper compares MOPS with GPT2w).

import functools
import glob
import re
from pathlib import Path

import numpy as np

from snakemake.logging import logger

from tropobound.config import check_config, check_path, check_window, clear_stale_snakemake_locks, outside_links
from tropobound.errors import ConfigError, InputError
from tropobound.io.imu import recording_name
from tropobound.io.residuals import fleet_index, open_source, station_chunk
from tropobound.runs import replace_earlier_run, write_record
from tropobound.plan import deployed_model_path, groups_of_stations, inventory_years, ztd_file_groups, ztd_inventory
from tropobound.stages.gridding import chunk_starts
from tropobound.stages.groups import group_settings
from tropobound.synthetic.fleet import station_names

SYNTHETIC_INPUT = "resources/default_fleet.nc"
SYNTHETIC_TRUTH = "resources/default_fleet.truth.json"
# Software of every rule (see the file); relative to workflow/rules/.
CONDA_ENV = "../envs/tropobound.yaml"


def ztd_files():
    """Measured-delay files named by the `ztd.files` glob patterns (sorted, deduplicated)."""
    out = sorted({p for pat in config["ztd"]["files"] for p in glob.glob(pat)})
    if config["ztd"]["files"] and not out:
        raise WorkflowError(f"ztd.files {config['ztd']['files']} match no file")
    try:
        return [check_path(p, "ztd.files") for p in out]
    except ConfigError as exc:
        raise WorkflowError(str(exc))


def from_ztd():
    return bool(config["ztd"]["files"])


@functools.cache
def inventory():
    """Kind, stations and years of every measured-delay file, from names and headers (tropobound.plan)."""
    try:
        return ztd_inventory(ztd_files())
    except InputError as exc:
        raise WorkflowError(str(exc))


@functools.cache
def ztd_groups():
    """The measured-delay files (by place in the inventory) cut into `ztd_parse` jobs of `ztd.group_mb` of text."""
    return ztd_file_groups(inventory(), float(config["ztd"]["group_mb"]))


def ztd_group_labels():
    return [batch_label(g) for g in range(len(ztd_groups()))]


def ztd_group_files(wildcards):
    """The files of parsing job `wildcards.group`."""
    return [inventory()[k].path for k in ztd_groups()[int(wildcards.group)]]


def ztd_group_numbers(wildcards):
    """Each file's place in the run's sorted list of files (the rank of duplicates across files)."""
    return ztd_groups()[int(wildcards.group)]


def ztd_group_text_mb(wildcards, largest=False):
    """Text of parsing job `wildcards.group` (MB): all its files', or its largest file's."""
    sizes = [inventory()[k].text_bytes / 1e6 for k in ztd_groups()[int(wildcards.group)]]
    return max(sizes) if largest else sum(sizes)


def ztd_batch_rows(wildcards):
    """The parsed groups that hold a station of batch `wildcards.batch` (all of them for network files)."""
    groups = groups_of_stations(inventory(), ztd_groups(), batch_members(wildcards))
    return [f"results/ztd/parsed/{batch_label(g)}.parquet" for g in groups]


def ztd_batch_screen(wildcards):
    """The screening keys of `ztd` for one batch: per-station entries of its own stations only (an edit of
    one station's barometer reruns that station's batch)."""
    members = set(batch_members(wildcards))
    return {
        "outlier_k": config["ztd"]["outlier_k"],
        "ztd_range_m": config["ztd"]["plausible_m"],
        "pressure_range_hpa": {k: v for k, v in config["ztd"]["pressure_range_hpa"].items() if k in members},
        "barometer_faults": {k: v for k, v in config["ztd"]["barometer_faults"].items() if k in members},
    }


@functools.cache
def residual_source():
    """The configured residuals: a netCDF file, a zarr store, or a glob pattern of netCDF files (sorted)."""
    spec = config["residuals"]
    try:
        check_path(spec, "residuals")
    except ConfigError as exc:
        raise WorkflowError(str(exc))
    if glob.has_magic(spec):
        files = sorted(glob.glob(spec))
        if not files:
            raise WorkflowError(f"residuals: the pattern {spec!r} matches no file")
        try:
            return [check_path(f, "residuals") for f in files]
        except ConfigError as exc:
            raise WorkflowError(str(exc))
    return spec


def runs():
    """(name, prefix, residual source) of every run."""
    if from_ztd():
        return [(m, f"results/{m}/", residual_batches(m)) for m in config["ztd"]["models"]]
    return [("", "results/", residual_source() if config["residuals"] else SYNTHETIC_INPUT)]


def residual_batches(model):
    """The residual files of a run from measured delays: one per station batch."""
    return [f"results/residuals/{model}/{b}.nc" for b in batch_labels()]


def run_values():
    """Values of the `{run}` wildcard: "" for the default run (outputs under results/), "{model}/" for measured delays."""
    return [f"{m}/" for m in config["ztd"]["models"]] if from_ztd() else [""]


def run_input(wildcards):
    """The residual file of the run `wildcards.run`."""
    return {prefix[len("results/") :]: inp for _name, prefix, inp in runs()}[wildcards.run]


def run_name(wildcards):
    return wildcards.run.rstrip("/")


wildcard_constraints:
    run="(" + "|".join(re.escape(v) for v in run_values()) + ")",
    batch=r"\d{5}",
    group=r"\d{5}",


@functools.cache  # read once per DAG build: several rule definitions ask
def stations():
    """Station ids, known when the DAG is built, each checked against `tropobound.ids`.

    For a user file only its coordinates are read here (and the window checked
    against its sample interval); for measured delays, the site codes of the
    file names or SINEX blocks; full validation is the `validate_residuals`
    rule, which runs before any per-station work.
    """
    try:
        if from_ztd():
            return sorted({s for f in inventory() for s in f.stations})
        if not config["residuals"]:
            return station_names(int(config["synthetic"]["n_stations"]))
        ids, dt = fleet_index(residual_source())
        check_window(float(config["window"]["T1_s"]), float(config["window"]["T2_s"]), dt)
        return ids
    except (InputError, ConfigError) as exc:
        raise WorkflowError(str(exc))


@functools.cache
def copies_input():
    """Whether validation also writes a copy of the input (`results/data/residuals.nc`) for the stages to read.

    Not for the inputs this workflow writes (the synthetic fleet, one station a chunk; residuals
    from measured delays, contiguous with `station` first), nor for a user's netCDF file or zarr
    store whose storage chunk holds at most a batch of stations: the stages read those directly. A set of files, or a layout where
    reading one station reads more than a batch (chunked by time, stations along the fast
    dimension), is copied once, one station a chunk.
    """
    if from_ztd() or not config["residuals"]:
        return False
    try:
        return station_chunk(residual_source(), config["variable"]) > batch_size(len(stations()))
    except InputError as exc:
        raise WorkflowError(str(exc))


def source_variable(wildcards):
    """The residual variable of a run's input (residuals from measured delays always say `residual`)."""
    return "residual" if wildcards.run else config["variable"]


def residual_store(wildcards):
    """What the stages read once validation has passed: the input itself, or its validated copy."""
    return f"results/{wildcards.run}data/residuals.nc" if copies_input() else run_input(wildcards)


def batch_store(wildcards):
    """What a PSD batch reads: a run from measured delays has its batch's own residual file."""
    if from_ztd():
        return f"results/residuals/{run_name(wildcards)}/{wildcards.batch}.nc"
    return residual_store(wildcards)


def store_variable(wildcards):
    return "residual" if copies_input() else source_variable(wildcards)


def validation_outputs():
    """validate_residuals' outputs: the gap table and the record of the check, and the copy if one is made."""
    out = {"gaps": "results/{run}data/gaps.csv", "record": "results/{run}data/validation.json"}
    return out | ({"validated_copy": "results/{run}data/residuals.nc"} if copies_input() else {})


def check_settings():
    """Refuse inconsistent settings and bad station ids before any job runs; log the warnings."""
    try:
        warnings = check_config(config)
    except ConfigError as exc:
        raise WorkflowError(str(exc))
    for w in warnings:
        logger.warning(w)
    lock_run_directory()
    stations()


#: Bounds of the automatic batch size (`psd.batch_size: auto`): at least this many stations per PSD
#: job (a process start costs about 2.5 s), at most this many (a job holds its batch: 64, 128 and 256
#: station-years of 5-min data peak at 350, 500 and 820 MB).
AUTO_BATCH = (20, 256)


def batch_size(n_stations):
    """Stations per PSD job: `psd.batch_size`, or for `auto` about n/16 within AUTO_BATCH, divided by the
    record's length in years (a job holds its stations' whole records: memory follows station-years)."""
    size = config["psd"]["batch_size"]
    if size == "auto":
        lo, hi = AUTO_BATCH
        return max(1, int(min(hi, max(lo, -(-n_stations // 16))) // config_years()))
    return int(size)


@functools.cache
def batches():
    """Stations cut into PSD jobs of `batch_size` stations: one process per batch, not per station."""
    ids = stations()
    size = batch_size(len(ids))
    return [ids[i : i + size] for i in range(0, len(ids), size)]


def batch_label(b):
    return f"{b:05d}"


def batch_labels():
    return [batch_label(b) for b in range(len(batches()))]


#: Fewest stations per Kalman-check job (`verify_batch`): small fleets get a few jobs, not one per PSD batch.
VERIFY_MIN_STATIONS = 100
#: Kalman-check jobs a large fleet is cut into (each then holds n/VERIFY_JOBS stations).
VERIFY_JOBS = 40


@functools.cache
def verify_groups():
    """PSD batch labels grouped into Kalman-check jobs of at least VERIFY_MIN_STATIONS stations, or n/VERIFY_JOBS
    for a fleet of n (a job start costs ~2 s: 10,000 stations make 40 jobs, not 157), divided by the record's
    length in years (a job holds its stations' records)."""
    labels = batch_labels()
    size = len(batches()[0]) if batches() else 1
    want = max(VERIFY_MIN_STATIONS, -(-len(stations()) // VERIFY_JOBS)) / config_years()
    k = max(1, -(-int(want) // size))
    return {labels[i]: labels[i : i + k] for i in range(0, len(labels), k)}


def verify_group_segments(wildcards):
    """The segment tables of the PSD batches of Kalman-check job `wildcards.batch`."""
    return [f"results/{wildcards.run}psd/batches/{b}.segments.csv" for b in verify_groups()[wildcards.batch]]


def verify_group_members(wildcards):
    """Station ids of Kalman-check job `wildcards.batch` (its PSD batches' stations)."""
    return [s for b in verify_groups()[wildcards.batch] for s in batches()[int(b)]]


def batch_members(wildcards):
    """Station ids of the batch `wildcards.batch`."""
    return batches()[int(wildcards.batch)]


def batch_files(suffix):
    """Every batch's file `psd/batches/{batch}{suffix}` of the run `{run}` (an input function)."""
    return lambda wildcards: [f"results/{wildcards.run}psd/batches/{b}{suffix}" for b in batch_labels()]


def psd_batch_mem_mb(wildcards, attempt):
    """Memory of a PSD job (MB): a base plus 4 MB per station-year of 5-min data (measured: 350, 500 and
    820 MB at 64, 128 and 256), doubled on a retry."""
    n_epochs_years = len(batch_members(wildcards)) * config_years()
    return int((400 + 4 * n_epochs_years) * attempt)


def psd_batch_runtime(wildcards, attempt):
    """Run time of a PSD job (minutes): ~1 s CPU per station-year, with a wide margin, doubled on a retry."""
    return int((10 + len(batch_members(wildcards)) * config_years() / 6) * attempt)


@functools.cache
def config_years():
    """Length of the record in years, at least 1 (for resource estimates only)."""
    if from_ztd():
        return inventory_years(inventory())
    if not config["residuals"]:
        return max(1.0, (config["synthetic"].get("days") or 365) / 365)
    with open_source(residual_source()) as ds:
        span = (ds["time"].values[-1] - ds["time"].values[0]) / np.timedelta64(1, "D")
    return max(1.0, float(span) / 365)


def run_targets(prefix):
    """What a run leaves: the model (written by `verify`, with its verdict), the envelope, tables, the check."""
    return [
        f"{prefix}envelope.nc",
        f"{prefix}model/fleet_model.json",
        f"{prefix}model/frontier.csv",
        f"{prefix}model/coverage.csv",
        f"{prefix}model/coverage.json",
        f"{prefix}model/coverage_units.csv",
        f"{prefix}segments.csv",
        f"{prefix}verify/summary.csv",
        f"{prefix}verify/verify.json",
        f"{prefix}verify/model_comparison.csv",
        f"{prefix}verify/bias.csv",
        *([f"{prefix}model/groups.json"] if groups_settings() else []),
    ]


# beside the checkout (this file is workflow/rules/common.smk), also when the workflow is used as a module
SHARED_GPT2W = Path(workflow.current_basedir).parents[1].parent / "shared" / "data" / "gpt_grids" / "gpt2_5w.grd"


def gpt2w_grid():
    """The configured GPT2w grid, else the project's shared copy where it exists, else none."""
    if config["ztd"]["gpt2w_grid"]:
        return config["ztd"]["gpt2w_grid"]
    return str(SHARED_GPT2W) if SHARED_GPT2W.exists() else ""


def branch_threads(wildcards):
    """Threads of `verify` and of `report_figures`, which run side by side after the fit: half the cores.

    A function, so that `workflow.cores` is read when a job is scheduled, not while the workflow
    is parsed (`snakemake --report` and `--executor` runs give no --cores).
    """
    try:
        return max(1, workflow.cores // 2)
    except WorkflowError:
        return 1


def psd_settings():
    """The `psd` keys that shape a PSD (not `threads` or `batch_size`, which only say how it is run)."""
    return {k: config["psd"][k] for k in ("estimator", "pad_factor", "confidence")}


def model_settings():
    """The configuration a fleet model depends on: recorded in its provenance, a rerun trigger of the fit only."""
    keys = ("residuals", "variable", "ztd", "window", "segmentation", "classification", "validation", "bound")
    ztd = {k: v for k, v in config["ztd"].items() if k != "group_mb"}  # how the files are read, not what
    bound = {k: v for k, v in config["bound"].items() if k != "groups"}  # the group bounds' own rule reads it
    return {**{k: config[k] for k in keys}, "ztd": ztd, "bound": bound, "psd": psd_settings()}


def fit_settings():
    """The `bound` keys a fit depends on (not `margin_db`, which only `fit_bound` applies, nor the coverage level,
    which only the calibration's quantile reads)."""
    skip = ("margin_db", "coverage", "coverage_strict", "groups")
    return {k: v for k, v in config["bound"].items() if k not in skip}


def groups_settings():
    """`bound.groups` with its defaults (None: no groups)."""
    return group_settings(config["bound"].get("groups"))


def season_settings():
    """The seasons a PSD job cuts its segments at (`bound.groups` by season), else None."""
    g = groups_settings()
    return g["seasons"] if g and g["by"] == "season" else None


def imu_settings(*keys):
    """The `imu` keys a rule uses (so that `imu.threads` or `imu.in_report` rerun nothing)."""
    return {k: config["imu"][k] for k in keys}


def cache_dir():
    """The content-addressed cache of the fit's linear programs, the Kalman check and the report pages ('' when off)."""
    return config["cache"]["dir"] if config["cache"]["enabled"] else ""


def imu_synthetic_names():
    n = int(config["imu"]["synthetic"]["n_recordings"])
    return [f"synthetic_{k:02d}" for k in range(n)]


def imu_recordings():
    """Recording name (file stem) -> path: the `imu.recordings` globs, else the synthetic default."""
    pats = config["imu"]["recordings"]
    if not pats:
        return {r: f"resources/imu/{r}.nc" for r in imu_synthetic_names()}
    paths = sorted({p for pat in pats for p in glob.glob(pat)})
    if not paths:
        raise WorkflowError(f"imu.recordings {pats} match no file")
    out = {}
    for p in paths:
        try:
            name = recording_name(check_path(p, "imu.recordings"))
        except (InputError, ConfigError) as exc:
            raise WorkflowError(str(exc))
        if name in out:
            raise WorkflowError(f"imu.recordings: two recordings named {name!r}: {out[name]} and {p}")
        out[name] = p
    return out


def imu_spectra_files():
    return [f"results/imu/spectra/{r}.nc" for r in imu_recordings()]


_RUN_LOCK = []  # the open lock file of this run, held until the process exits


def lock_run_directory():
    """One run at a time in a working directory, told plainly (Snakemake would say "incomplete files").

    An exclusive `flock` on `.snakemake/tropobound.lock`, taken by the main
    Snakemake process and released by the kernel when it exits, however it
    exits: no stale lock to remove by hand.
    """
    import fcntl
    import os
    import sys
    import time

    if not workflow.is_main_process or workflow.dryrun or _RUN_LOCK:
        return
    path = Path(".snakemake") / "tropobound.lock"
    path.parent.mkdir(exist_ok=True)
    fh = open(path, "a+")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.seek(0)
        holder = fh.read().strip() or "unknown"
        fh.close()
        raise WorkflowError(
            f"another Snakemake run is working in {Path.cwd()} ({holder}); wait for it to finish. "
            "Its outputs are being written, not left incomplete: do not use --rerun-incomplete or --unlock."
        )
    fh.seek(0)
    fh.truncate()
    fh.write(f"pid {os.getpid()}, started {time.strftime('%Y-%m-%d %H:%M:%S')}: {' '.join(sys.argv)}")
    fh.flush()
    _RUN_LOCK.append(fh)
    for stale in clear_stale_snakemake_locks("."):  # holding the flock, no other run is here: a killed run's
        logger.warning(f"removed the stale Snakemake lock {stale} of a run that did not end (killed?)")
    links = outside_links(".", ("results", "logs", "resources", ".snakemake/log"))
    if links:
        raise WorkflowError(
            "links in the run directory point outside it, so writes would land there: "
            + ", ".join(f"{a} -> {b}" for a, b in links)
            + "; remove them"
        )


def monitor_model(wildcards):
    """The deployed model `monitor.model` (tropobound.plan.deployed_model_path refuses one of this run's results)."""
    try:
        return deployed_model_path(config["monitor"]["model"])
    except ConfigError as exc:
        raise WorkflowError(str(exc))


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
