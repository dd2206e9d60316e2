"""The workflow's jobs planned from its configuration and inputs, while the DAG is built.

A *run* is one residual data set taken to one bound. Starting from residuals (the default) there is
one run, with outputs under ``results/``. Starting from measured zenith delays (``ztd.files``) there
is one run per tropospheric model, with outputs under ``results/{model}/`` (the paper compares MOPS
with GPT2w). Each run's stations are cut into PSD *batches* (one ``psd_batch`` job each), the
batches into Kalman-check groups, and measured-delay files into parsing groups
(:mod:`tropobound.plan.inventory`).

:class:`Plan` answers every question the rules ask of the configuration (their inputs, params,
resources and targets), so that ``workflow/rules/common.smk`` is only Snakemake glue and the
planning is tested without Snakemake (``tests/unit/plan/test_plan.py``).
"""

from __future__ import annotations

import functools
import glob
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from tropobound.config import check_path, check_window, group_settings
from tropobound.config_types import IMU_MODEL_KEYS, IMU_READ_KEYS, IMU_SPECTRA_KEYS, PSD_SHAPE_KEYS, model_settings
from tropobound.datasets import resolve as resolve_dataset
from tropobound.errors import ConfigError, InputError
from tropobound.ids import station_names
from tropobound.plan.inventory import (
    deployed_model_path,
    groups_of_stations,
    inventory_years,
    ztd_file_groups,
    ztd_inventory,
)

__all__ = [
    "RULES_WITH_SETTINGS",
    "Plan",
    "batch_label",
    "SYNTHETIC_INPUT",
    "SYNTHETIC_TRUTH",
    "AUTO_BATCH",
    "VERIFY_MIN_STATIONS",
    "VERIFY_JOBS",
]

SYNTHETIC_INPUT = "resources/default_fleet.nc"
SYNTHETIC_TRUTH = "resources/default_fleet.truth.json"
#: Bounds of the automatic batch size (``psd.batch_size: auto``): at least this many stations per PSD
#: job (a process start costs about 2.5 s, 0.9 s of it the change-point library's import), at most
#: this many (a job holds its batch: 64, 128 and 256 station-years of 5-min data peak at 350, 500 and
#: 820 MB).
AUTO_BATCH = (50, 256)
#: Fewest stations per Kalman-check job (``verify_batch``): small fleets get a few jobs, not one per PSD batch.
VERIFY_MIN_STATIONS = 100
#: Kalman-check jobs a large fleet is cut into (each then holds n/VERIFY_JOBS stations).
VERIFY_JOBS = 40


def _planning(method: Callable) -> Callable:
    """Turn the package's input and configuration errors into the plan's ``error``.

    :class:`ConfigError` and :class:`InputError` become Snakemake's ``WorkflowError``, which it reports without a
    traceback.
    """

    @functools.wraps(method)
    def wrapper(self: Plan, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except (ConfigError, InputError) as exc:
            if self.error is None:
                raise
            raise self.error(str(exc)) from None

    return wrapper


def _once(method: Callable) -> Callable:
    """Compute a plan's answer once (several rule definitions ask the same while the DAG is built)."""

    @functools.wraps(method)
    def wrapper(self: Plan):
        if method.__name__ not in self._answers:
            self._answers[method.__name__] = method(self)
        return self._answers[method.__name__]

    return wrapper


def _matching(patterns: list[str], key: str) -> list[str]:
    """Return the files the glob ``patterns`` of config ``key`` match, sorted, each once; none is an error.

    A pattern ``dataset:NAME/PATTERN`` matches that example data set's files in the data cache, which it fetches
    first where a file is missing (:func:`tropobound.datasets.resolve`).
    """
    out = sorted({p for pat in patterns for d in resolve_dataset(pat) for p in glob.glob(d)})
    if patterns and not out:
        raise ConfigError(key, f"{patterns} match no file")
    return out


def _one_file(path: str, key: str) -> str:
    """Return the file a configured path names: itself, or a data set's one file (``dataset:NAME/FILE``)."""
    files = resolve_dataset(path)
    if len(files) != 1:
        raise ConfigError(key, f"{path!r} names {len(files)} files, not one")
    return check_path(files[0], key)


def _with_run(path: str) -> str:
    """``path`` with the ``{run}`` wildcard before its file name (``""`` for the default run: the path itself)."""
    head, _, name = path.rpartition("/")
    return f"{head}/{{run}}{name}"


def batch_label(b: int) -> str:
    """Return the ``{batch}`` (and ``{group}``) wildcard of job ``b``: five digits."""
    return f"{b:05d}"


class Plan:
    """The jobs of one workflow run, planned from its configuration (the schema's, defaults filled in).

    Parameters
    ----------
    config : mapping
        The workflow's configuration; read when a question is asked, not copied.
    error : exception class, optional
        Raised, with the message, in place of :class:`ConfigError` and :class:`InputError`
        (``WorkflowError`` in ``common.smk``); by default those propagate.
    shared_gpt2w : path-like, optional
        A GPT2w grid used when ``ztd.gpt2w_grid`` is empty and it exists (the workflow gives the ``gpt-grids``
        data set's copy in the data cache).

    Notes
    -----
    Methods taking ``wildcards`` are Snakemake input and params functions: ``wildcards.run`` (``""``
    or ``"{model}/"``), ``wildcards.batch`` and ``wildcards.group`` (five digits).
    """

    def __init__(
        self, config: Mapping, *, error: type[Exception] | None = None, shared_gpt2w: str | Path | None = None
    ) -> None:
        self.config = config
        self.error = error
        self.shared_gpt2w = Path(shared_gpt2w) if shared_gpt2w else None
        self._answers: dict[str, object] = {}

    # measured delays

    @_planning
    def ztd_files(self) -> list[str]:
        """Measured-delay files named by the ``ztd.files`` glob patterns (sorted, deduplicated)."""
        return [check_path(p, "ztd.files") for p in _matching(self.config["ztd"]["files"], "ztd.files")]

    def from_ztd(self) -> bool:
        """Whether the run starts from measured delays (``ztd.files``) rather than residuals."""
        return bool(self.config["ztd"]["files"])

    @_once
    @_planning
    def inventory(self) -> list:
        """Kind, stations and years of every measured-delay file, from names and headers."""
        return ztd_inventory(self.ztd_files())

    @_once
    def ztd_groups(self) -> list[list[int]]:
        """Return the files (by place in the inventory) cut into ``ztd_parse`` jobs of ``ztd.group_mb``."""
        return ztd_file_groups(self.inventory(), float(self.config["ztd"]["group_mb"]))

    def ztd_group_labels(self) -> list[str]:
        """Return the ``{group}`` wildcard of every parsing job."""
        return [batch_label(g) for g in range(len(self.ztd_groups()))]

    def ztd_group_files(self, wildcards) -> list[str]:
        """Return the files of parsing job ``wildcards.group``."""
        return [self.inventory()[k].path for k in self.ztd_groups()[int(wildcards.group)]]

    def ztd_group_numbers(self, wildcards) -> list[int]:
        """Each file's place in the run's sorted list of files (the rank of duplicates across files)."""
        return self.ztd_groups()[int(wildcards.group)]

    def ztd_group_text_mb(self, wildcards, largest: bool = False) -> float:
        """Text of parsing job ``wildcards.group`` (MB): all its files', or its largest file's."""
        sizes = [self.inventory()[k].text_bytes / 1e6 for k in self.ztd_groups()[int(wildcards.group)]]
        return max(sizes) if largest else sum(sizes)

    def ztd_batch_rows(self, wildcards) -> list[str]:
        """Return the parsed groups that hold a station of batch ``wildcards.batch`` (all of them for network files)."""
        groups = groups_of_stations(self.inventory(), self.ztd_groups(), self.batch_members(wildcards))
        return [f"results/ztd/parsed/{batch_label(g)}.parquet" for g in groups]

    def ztd_batch_screen(self, wildcards) -> dict:
        """Return the screening keys of ``ztd`` for one batch.

        Per-station entries of its own stations only (an edit of one station's barometer reruns that station's batch).
        """
        members = set(self.batch_members(wildcards))
        ztd = self.config["ztd"]
        return {
            "outlier_k": ztd["outlier_k"],
            "ztd_range_m": ztd["plausible_m"],
            "pressure_range_hpa": {k: v for k, v in ztd["pressure_range_hpa"].items() if k in members},
            "barometer_faults": {k: v for k, v in ztd["barometer_faults"].items() if k in members},
        }

    @_planning
    def gpt2w_grid(self) -> str:
        """Return the configured GPT2w grid, else the example data set's copy in the data cache, else ``""``.

        ``ztd.gpt2w_grid`` is a path or a data set's file (``dataset:gpt-grids/gpt2_5w.grd``).
        """
        if self.config["ztd"]["gpt2w_grid"]:
            return _one_file(self.config["ztd"]["gpt2w_grid"], "ztd.gpt2w_grid")
        return str(self.shared_gpt2w) if self.shared_gpt2w and self.shared_gpt2w.exists() else ""

    @_planning
    def stations_csv(self) -> str:
        """Return the configured station coordinates (``ztd.stations_csv``: a path or a data set's file), or ``""``."""
        path = self.config["ztd"]["stations_csv"]
        return _one_file(path, "ztd.stations_csv") if path else ""

    # runs and their residuals

    @_once
    @_planning
    def residual_source(self) -> str | list[str]:
        """Return the configured residuals: a netCDF file, a zarr store, or a glob pattern of netCDF files (sorted)."""
        spec = check_path(self.config["residuals"], "residuals")
        if not glob.has_magic(spec):
            return spec
        files = sorted(glob.glob(spec))
        if not files:
            raise ConfigError("residuals", f"the pattern {spec!r} matches no file")
        return [check_path(f, "residuals") for f in files]

    def runs(self) -> list[tuple[str, str, object]]:
        """(name, prefix, residual source) of every run."""
        if self.from_ztd():
            return [(m, f"results/{m}/", self.residual_batches(m)) for m in self.config["ztd"]["models"]]
        return [("", "results/", self.residual_source() if self.config["residuals"] else SYNTHETIC_INPUT)]

    def residual_batches(self, model: str) -> list[str]:
        """Return the residual files of a run from measured delays: one per station batch."""
        return [f"results/residuals/{model}/{b}.nc" for b in self.batch_labels()]

    def run_values(self) -> list[str]:
        """Values of the ``{run}`` wildcard: ``""`` for the default run, ``"{model}/"`` for measured delays."""
        return [f"{m}/" for m in self.config["ztd"]["models"]] if self.from_ztd() else [""]

    def run_input(self, wildcards):
        """Return the residual file (or files) of the run ``wildcards.run``."""
        return {prefix[len("results/") :]: inp for _name, prefix, inp in self.runs()}[wildcards.run]

    @staticmethod
    def run_name(wildcards) -> str:
        """Return the run's name: its model, or ``""``."""
        return wildcards.run.rstrip("/")

    @_once
    @_planning
    def stations(self) -> list[str]:
        """Station ids, known when the DAG is built, each checked against :mod:`tropobound.ids`.

        For a user file only its coordinates are read here (and the window checked against its sample
        interval); for measured delays, the site codes of the file names or SINEX blocks; full validation is
        the ``validate_residuals`` rule, which runs before any per-station work.
        """
        if self.from_ztd():
            return sorted({s for f in self.inventory() for s in f.stations})
        if not self.config["residuals"]:
            return station_names(int(self.config["synthetic"]["n_stations"]))
        from tropobound.io.residuals import fleet_index  # netCDF readers, only for a user's file

        ids, dt = fleet_index(self.residual_source())
        check_window(float(self.config["window"]["T1_s"]), float(self.config["window"]["T2_s"]), dt)
        return ids

    @_once
    @_planning
    def copies_input(self) -> bool:
        """Whether validation also writes a copy of the input (``results/data/residuals.nc``) for the stages.

        Not for the inputs this workflow writes (the synthetic fleet, one station a chunk; residuals from
        measured delays, contiguous with ``station`` first), nor for a user's netCDF file or zarr store whose
        storage chunk holds at most a batch of stations: the stages read those directly. A set of files, or
        a layout where reading one station reads more than a batch, is copied once, one station a chunk.
        """
        if self.from_ztd() or not self.config["residuals"]:
            return False
        from tropobound.io.residuals import station_chunk

        return station_chunk(self.residual_source(), self.config["variable"]) > self.batch_size(len(self.stations()))

    def source_variable(self, wildcards) -> str:
        """Return the residual variable of a run's input (residuals from measured delays always say ``residual``)."""
        return "residual" if wildcards.run else self.config["variable"]

    def residual_store(self, wildcards):
        """Return what the stages read once validation has passed: the input itself, or its validated copy."""
        return f"results/{wildcards.run}data/residuals.nc" if self.copies_input() else self.run_input(wildcards)

    def batch_store(self, wildcards):
        """Return what a PSD batch reads: a run from measured delays has its batch's own residual file."""
        if self.from_ztd():
            return f"results/residuals/{self.run_name(wildcards)}/{wildcards.batch}.nc"
        return self.residual_store(wildcards)

    def store_variable(self, wildcards) -> str:
        """Return the residual variable of what the stages read."""
        return "residual" if self.copies_input() else self.source_variable(wildcards)

    def simulates(self) -> bool:
        """Whether the run's input is the embedded synthetic fleet (no ``residuals`` file, no measured delays)."""
        return not (self.config["residuals"] or self.from_ztd())

    def validation_input(self, wildcards):
        """Return what ``validate_residuals``' job reads: the run's input, or nothing (it generates the fleet)."""
        return [] if self.simulates() else self.run_input(wildcards)

    def validation_outputs(self) -> dict[str, str]:
        """``validate_residuals``' outputs: the gap table, the record of the check, and the copy if one is made.

        With the synthetic default fleet, also the fleet and its truth: the job generates them, then checks them
        (one job, not two one after the other; ``{run}`` is ``""`` there, as Snakemake wants it in every output).
        """
        out = {"gaps": "results/{run}data/gaps.csv", "record": "results/{run}data/validation.json"}
        if self.simulates():
            out |= {"synthetic": _with_run(SYNTHETIC_INPUT), "truth": _with_run(SYNTHETIC_TRUTH)}
        return out | ({"validated_copy": "results/{run}data/residuals.nc"} if self.copies_input() else {})

    # batches and resources

    def batch_size(self, n_stations: int) -> int:
        """Stations per PSD job.

        ``psd.batch_size``, or for ``auto`` about n/16 within :data:`AUTO_BATCH`, divided by the record's length in
        years (a job holds its stations' whole records).
        """
        size = self.config["psd"]["batch_size"]
        if size == "auto":
            lo, hi = AUTO_BATCH
            return max(1, int(min(hi, max(lo, -(-n_stations // 16))) // self.config_years()))
        return int(size)

    @_once
    def batches(self) -> list[list[str]]:
        """Stations cut into PSD jobs of :meth:`batch_size` stations: one process per batch, not per station."""
        ids = self.stations()
        size = self.batch_size(len(ids))
        return [ids[i : i + size] for i in range(0, len(ids), size)]

    def batch_labels(self) -> list[str]:
        """Return the ``{batch}`` wildcard of every PSD job."""
        return [batch_label(b) for b in range(len(self.batches()))]

    def batch_members(self, wildcards) -> list[str]:
        """Station ids of the batch ``wildcards.batch``."""
        return self.batches()[int(wildcards.batch)]

    def batch_files(self, suffix: str) -> Callable:
        """Return an input function: every batch's file ``psd/batches/{batch}{suffix}`` of the run ``{run}``."""
        return lambda wildcards: [f"results/{wildcards.run}psd/batches/{b}{suffix}" for b in self.batch_labels()]

    @_once
    def verify_groups(self) -> dict[str, list[str]]:
        """Return the PSD batch labels grouped into Kalman-check jobs.

        At least :data:`VERIFY_MIN_STATIONS` stations a job, or n/:data:`VERIFY_JOBS` for a fleet of n (10,000 stations
        make 40 jobs, not 157), divided by the record's length in years (a job holds its stations' records).
        """
        labels = self.batch_labels()
        size = len(self.batches()[0]) if self.batches() else 1
        want = max(VERIFY_MIN_STATIONS, -(-len(self.stations()) // VERIFY_JOBS)) / self.config_years()
        k = max(1, -(-int(want) // size))
        return {labels[i]: labels[i : i + k] for i in range(0, len(labels), k)}

    def verify_group_segments(self, wildcards) -> list[str]:
        """Return the segment tables of the PSD batches of Kalman-check job ``wildcards.batch``."""
        return [f"results/{wildcards.run}psd/batches/{b}.segments.csv" for b in self.verify_groups()[wildcards.batch]]

    def verify_group_members(self, wildcards) -> list[str]:
        """Station ids of Kalman-check job ``wildcards.batch`` (its PSD batches' stations)."""
        return [s for b in self.verify_groups()[wildcards.batch] for s in self.batches()[int(b)]]

    def psd_batch_mem_mb(self, wildcards, attempt: int) -> int:
        """Return the memory of a PSD job (MB): a base plus 4 MB per station-year of 5-min data.

        Measured: 350, 500 and 820 MB at 64, 128 and 256 station-years. Doubled on a retry.
        """
        return int((400 + 4 * len(self.batch_members(wildcards)) * self.config_years()) * attempt)

    def psd_batch_runtime(self, wildcards, attempt: int) -> int:
        """Run time of a PSD job (minutes): ~1 s CPU per station-year, with a wide margin, doubled on a retry."""
        return int((10 + len(self.batch_members(wildcards)) * self.config_years() / 6) * attempt)

    @_once
    @_planning
    def config_years(self) -> float:
        """Length of the record in years, at least 1 (for resource estimates only)."""
        if self.from_ztd():
            return inventory_years(self.inventory())
        if not self.config["residuals"]:
            return max(1.0, (self.config["synthetic"].get("days") or 365) / 365)
        from tropobound.io.residuals import open_source

        with open_source(self.residual_source()) as ds:
            span = (ds["time"].values[-1] - ds["time"].values[0]) / np.timedelta64(1, "D")
        return max(1.0, float(span) / 365)

    def run_targets(self, prefix: str) -> list[str]:
        """Return what a run leaves: the model (written by ``verify``, with its verdict), envelope, tables, check."""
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
            *([f"{prefix}model/groups.json"] if self.groups_settings() else []),
            *self.export_targets(prefix),
        ]

    def export_targets(self, prefix: str) -> list[str]:
        """Return a run's tropospheric exports (rule ``export_model``)."""
        d = f"{prefix}model/exports"
        return [f"{d}/troposphere.json", f"{d}/rtklib.conf", f"{d}/frontier.csv", f"{d}/kalman_check.csv"]

    def imu_export_targets(self) -> list[str]:
        """Return the IMU exports (rule ``export_imu``)."""
        d = "results/imu/exports"
        return [
            f"{d}/kalibr.yaml",
            f"{d}/vins_fusion.yaml",
            f"{d}/imu_noise.json",
            f"{d}/frontier.csv",
            f"{d}/kalman_check.csv",
        ]

    # the keys each rule reads

    def psd_settings(self) -> dict:
        """Return the ``psd`` keys that shape a PSD (not ``threads`` or ``batch_size``: how it is run)."""
        return {k: self.config["psd"][k] for k in PSD_SHAPE_KEYS}

    def model_settings(self) -> dict:
        """Return the configuration a fleet model depends on (:func:`tropobound.config_types.model_settings`)."""
        return model_settings(self.config)

    def fit_settings(self) -> dict:
        """Return the ``bound`` keys a fit depends on.

        Not ``margin_db``, which only ``fit_bound`` applies, nor the coverage level, its confidence and tail, which
        only the calibration's quantile reads.
        """
        skip = ("margin_db", "coverage", "coverage_strict", "confidence", "tail", "groups")
        return {k: v for k, v in self.config["bound"].items() if k not in skip}

    def groups_settings(self) -> dict | None:
        """``bound.groups`` with its defaults (None: no groups)."""
        g = group_settings(self.config["bound"]["groups"])
        return None if g is None else g.model_dump()

    def season_settings(self) -> list | None:
        """Return the seasons a PSD job cuts its segments at (``bound.groups`` by season), else None."""
        g = self.groups_settings()
        return g["seasons"] if g and g["by"] == "season" else None

    def imu_settings(self, *keys: str) -> dict:
        """Return the ``imu`` keys a rule uses (so that ``imu.threads`` or ``imu.in_report`` rerun nothing)."""
        return {k: self.config["imu"][k] for k in keys}

    def cache_dir(self) -> str:
        """Return the content-addressed cache of the fit's programs, the Kalman check and the pages (``""``: off)."""
        return self.config["cache"]["dir"] if self.config["cache"]["enabled"] else ""

    @_planning
    def monitor_model(self, wildcards=None) -> str:
        """Return the deployed model ``monitor.model`` (refused when it is one of this run's results)."""
        return deployed_model_path(self.config["monitor"]["model"])

    def rule_settings(self, rule: str) -> dict:
        """Return a rule's params that the configuration decides, by name: values, or functions of a job's wildcards.

        A rule takes them as ``**PLAN.rule_settings(name)``, so that an edit of the configuration reruns
        exactly the rules whose params change (Snakemake's ``params`` rerun trigger).
        ``tests/unit/plan/test_plan.py`` edits every key of the schema and checks which rules' params change against
        its table.
        """
        return _RULE_SETTINGS[rule](self)

    # inertial sensors

    def imu_synthetic_names(self) -> list[str]:
        """Return the synthetic default recordings' names."""
        return [f"synthetic_{k:02d}" for k in range(int(self.config["imu"]["synthetic"]["n_recordings"]))]

    @_once
    @_planning
    def imu_recordings(self) -> dict[str, str]:
        """Return each recording's path by its name (file stem): ``imu.recordings``, else the synthetic default."""
        patterns = self.config["imu"]["recordings"]
        if not patterns:
            return {r: f"resources/imu/{r}.nc" for r in self.imu_synthetic_names()}
        out: dict[str, str] = {}
        from tropobound.io.imu import recording_name

        for p in _matching(patterns, "imu.recordings"):
            name = recording_name(check_path(p, "imu.recordings"))
            if name in out:
                raise ConfigError("imu.recordings", f"two recordings named {name!r}: {out[name]} and {p}")
            out[name] = p
        return out

    def imu_spectra_files(self) -> list[str]:
        """Each recording's spectra file."""
        return [f"results/imu/spectra/{r}.nc" for r in self.imu_recordings()]


def _chunk_starts(p: Plan) -> list[str]:
    """Return where a parsing job cuts its row groups (:func:`tropobound.stages.gridding.chunk_starts`).

    Empty unless the residuals come from measured delays (the rule is defined then, never run).
    """
    if not p.from_ztd():
        return []
    from tropobound.stages.gridding import chunk_starts  # the parsers' stack, only for measured delays

    return chunk_starts(p.batches(), p.config_years())


#: Each rule's configured params (:meth:`Plan.rule_settings`): values, or functions of a job's wildcards.
_RULE_SETTINGS: dict[str, Callable[[Plan], dict]] = {
    "ztd_parse": lambda p: {
        "file_numbers": p.ztd_group_numbers,
        "split_at": _chunk_starts(p),
    },
    "ztd_plan": lambda p: {"stations": p.stations() if p.from_ztd() else []},
    "ztd_grid": lambda p: {"stations": p.batch_members, "screen": p.ztd_batch_screen},
    "ztd_residuals": lambda p: {"grid": p.gpt2w_grid()},
    "validate_residuals": lambda p: {
        "synthetic": p.config["synthetic"] if p.simulates() else {},
        "variable": p.source_variable,
        "window": p.config["window"],
        "validation": p.config["validation"],
    },
    "psd_batch": lambda p: {
        "stations": p.batch_members,
        "variable": p.store_variable,
        "window": p.config["window"],
        "psd": p.psd_settings(),
        "segmentation": p.config["segmentation"],
        "classification": p.config["classification"],
        "seasons": p.season_settings(),
        "cache": p.cache_dir(),
    },
    "fit_bound": lambda p: {
        "settings": p.model_settings(),
        "by_year": p.config["coverage"]["by_year"],
        "cache": p.cache_dir(),
    },
    "bound_groups": lambda p: {
        "groups": p.groups_settings(),
        "bound": p.fit_settings(),
        "level": p.config["bound"]["coverage"],
        "confidence": p.config["bound"]["confidence"],
        "tail": p.config["bound"]["tail"],
        "margin_db": p.config["bound"]["margin_db"],
        "by_year": p.config["coverage"]["by_year"],
        "cache": p.cache_dir(),
    },
    "verify_batch": lambda p: {
        "stations": p.verify_group_members,
        "variable": p.store_variable,
        "cache": p.cache_dir(),
    },
    "verify": lambda p: {"cache": p.cache_dir()},
    "guarantee": lambda p: {
        "runs": [name or "default" for name, _prefix, _input in p.runs()],
        "allow_violation": p.config["verify"]["allow_violation"],
        "cache": p.cache_dir(),
    },
    "report_figures": lambda p: {
        "name": p.run_name,
        "variable": p.store_variable,
        "cache": p.cache_dir(),
        "report": p.config["report"],
    },
    "report": lambda p: {
        "runs": [(name, prefix) for name, prefix, _input in p.runs()],
        "groups": bool(p.groups_settings()),
        "cache": p.cache_dir(),
        "cache_max_mb": p.config["cache"]["max_mb"],
    },
    "monitor_check": lambda p: {"confidence": p.config["monitor"]["confidence"]},
    "export_model": lambda p: {
        "export": {"dt_s": p.config["export"]["dt_s"]},
        "filter": p.config["bound"]["filter"],
        "variable": p.store_variable,
    },
    "export_imu": lambda p: {
        "export": {k: p.config["export"][k] for k in ("imu_horizon_s", "imu_fix_s")},
        "imu": p.imu_settings(*IMU_READ_KEYS),
    },
    "imu_simulate": lambda p: {"synthetic": p.config["imu"]["synthetic"]},
    "imu_spectra": lambda p: {"imu": p.imu_settings(*IMU_SPECTRA_KEYS)},
    "imu_model": lambda p: {"imu": p.imu_settings(*IMU_MODEL_KEYS)},
}

#: The rules whose params :meth:`Plan.rule_settings` gives.
RULES_WITH_SETTINGS = tuple(_RULE_SETTINGS)
