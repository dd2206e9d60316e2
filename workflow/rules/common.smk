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

from tropobound.io import InputError, station_ids
from tropobound.readers import ztd_station_ids
from tropobound.synthetic import station_names

SYNTHETIC_INPUT = "resources/default_fleet.nc"
SYNTHETIC_TRUTH = "resources/default_fleet.truth.json"
ZTD = "results/ztd/ztd.nc"
# Software of every rule (see the file); relative to workflow/rules/.
CONDA_ENV = "../envs/tropobound.yaml"


def ztd_files():
    """Measured-delay files named by the `ztd.files` glob patterns (sorted, deduplicated)."""
    out = sorted({p for pat in config["ztd"]["files"] for p in glob.glob(pat)})
    if config["ztd"]["files"] and not out:
        raise WorkflowError(f"ztd.files {config['ztd']['files']} match no file")
    return out


def from_ztd():
    return bool(config["ztd"]["files"])


def runs():
    """(name, prefix, residual file) of every run."""
    if from_ztd():
        return [(m, f"results/{m}/", f"results/residuals/{m}.nc") for m in config["ztd"]["models"]]
    return [("", "results/", config["residuals"] or SYNTHETIC_INPUT)]


def rule_suffix(name):
    return f"_{name}" if name else ""


@functools.cache  # read once per DAG build: several rule definitions ask
def stations():
    """Station ids, known when the DAG is built.

    For a user file only its station coordinate is read here; for measured
    delays, the site codes of the file names; full validation is the
    `validate_residuals` rule, which runs before any per-station work.
    """
    if from_ztd():
        try:
            return ztd_station_ids(ztd_files())
        except InputError as exc:
            raise WorkflowError(str(exc))
    if not config["residuals"]:
        return station_names(int(config["synthetic"]["n_stations"]))
    try:
        return station_ids(config["residuals"])
    except InputError as exc:
        raise WorkflowError(str(exc))


def batches():
    """Stations cut into PSD jobs of `psd.batch_size`: one process per batch, not per station."""
    ids = stations()
    size = int(config["psd"]["batch_size"])
    return [ids[i : i + size] for i in range(0, len(ids), size)]


def batch_label(b):
    return f"{b:05d}"


def run_targets(prefix):
    return [
        f"{prefix}envelope.nc",
        f"{prefix}model/fleet_model.json",
        f"{prefix}model/frontier.csv",
        f"{prefix}segments.csv",
        f"{prefix}verify/summary.csv",
        f"{prefix}verify/verify.json",
    ]


def log_dir(name):
    return f"{name}/" if name else ""


SHARED_GPT2W = Path(workflow.basedir).parent / "shared" / "data" / "gpt_grids" / "gpt2_5w.grd"


def gpt2w_grid():
    """The configured GPT2w grid, else the project's shared copy where it exists, else none."""
    if config["ztd"]["gpt2w_grid"]:
        return config["ztd"]["gpt2w_grid"]
    return str(SHARED_GPT2W) if SHARED_GPT2W.exists() else ""


def branch_threads():
    """Threads of `verify` and of `report_figures`, which run side by side after the fit."""
    return max(1, workflow.cores // 2)


def cache_dir():
    """The content-addressed cache of the Kalman check and the report pages ('' when off)."""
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
        name = re.sub(r"(\.csv)?(\.gz)?$|\.(nc4?|rda|RData|rdata)$", "", Path(p).name)
        if name in out:
            raise WorkflowError(f"imu.recordings: two recordings named {name!r}: {out[name]} and {p}")
        out[name] = p
    return out


def imu_spectra_files():
    return [f"results/imu/spectra/{r}.nc" for r in imu_recordings()]
