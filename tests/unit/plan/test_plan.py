"""The workflow's plan (tropobound.plan.Plan) on small inputs, without Snakemake: runs, batches, resources,
targets, the keys each rule reads, and the run directory's lock (tropobound.runs)."""

import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from tropobound.config import settings
from tropobound.errors import ConfigError, InputError
from tropobound.plan import AUTO_BATCH, RULES_WITH_SETTINGS, SYNTHETIC_INPUT, Plan
from tropobound.runs import RunDirectoryError, lock_run_directory
from tropobound.synthetic.fleet import generate_fleet
from tropobound.synthetic.products import network, write_sinex_days


def _plan(**overrides) -> Plan:
    return Plan(settings(overrides))


@pytest.mark.parametrize(
    ("n", "batch", "psd_jobs", "verify_jobs"), [(100, 50, 2, 1), (1000, 63, 16, 8), (10000, 256, 40, 40)]
)
def test_batches_follow_the_fleet(n, batch, psd_jobs, verify_jobs):
    """psd.batch_size auto: about n/16 stations a PSD job within AUTO_BATCH; Kalman-check jobs of at least
    max(100, n/40) stations, each made of whole PSD batches."""
    plan = _plan(synthetic={"n_stations": n})
    assert plan.batch_size(n) == batch and AUTO_BATCH[0] <= batch <= AUTO_BATCH[1]
    assert len(plan.batches()) == psd_jobs and sum(map(len, plan.batches())) == n
    groups = plan.verify_groups()
    assert len(groups) == verify_jobs
    assert [b for g in groups.values() for b in g] == plan.batch_labels()  # every batch once, in order
    members = plan.verify_group_members(SimpleNamespace(batch=next(iter(groups))))
    assert len(members) >= min(n, 100)


def test_a_longer_record_makes_smaller_batches_and_bigger_resources():
    one, three = _plan(synthetic={"n_stations": 1000}), _plan(synthetic={"n_stations": 1000, "days": 3 * 365})
    assert three.config_years() == 3.0 and one.config_years() == 1.0
    assert three.batch_size(1000) == one.batch_size(1000) // 3
    wc = SimpleNamespace(batch="00000")
    assert one.psd_batch_mem_mb(wc, 1) == 400 + 4 * 63 and one.psd_batch_mem_mb(wc, 2) == 2 * (400 + 4 * 63)
    assert three.psd_batch_runtime(wc, 1) == int(10 + 21 * 3 / 6)


def test_the_default_run_and_a_users_file():
    default = _plan()
    assert default.runs() == [("", "results/", SYNTHETIC_INPUT)] and default.run_values() == [""]
    assert default.stations()[:2] == ["S000", "S001"] and not default.copies_input()
    assert default.run_targets("results/")[:2] == ["results/envelope.nc", "results/model/fleet_model.json"]
    assert "results/model/groups.json" in _plan(bound={"groups": {"by": "season"}}).run_targets("results/")
    # the validation job generates the synthetic fleet it checks: it reads nothing, and writes the fleet too
    wc = SimpleNamespace(run="")
    assert default.simulates() and default.validation_input(wc) == []
    out = default.validation_outputs()
    assert (out["synthetic"], out["truth"]) == (
        "resources/{run}default_fleet.nc",
        "resources/{run}default_fleet.truth.json",
    )
    assert default.rule_settings("validate_residuals")["synthetic"] == default.config["synthetic"]


def test_a_residuals_glob_of_one_file_is_that_file_in_the_plan_and_the_provenance(tmp_path):
    """A ``residuals:`` glob that matches one file plans the one-file list and is recorded as that file and its
    digest, as the plain path would be (tests/workflow/ runs a glob of two files to the guarantee)."""
    import hashlib

    from tropobound.stages.provenance import input_digest

    ds, _ = generate_fleet(seed=3, n_stations=2, days=3, storm_station=None)
    ds.to_netcdf(tmp_path / "part0.nc")
    plan = _plan(residuals=str(tmp_path / "part*.nc"))
    assert plan.residual_source() == [str(tmp_path / "part0.nc")] and plan.stations() == ["S000", "S001"]
    digest = hashlib.sha256((tmp_path / "part0.nc").read_bytes()).hexdigest()
    assert input_digest(plan.residual_source()) == (str(tmp_path / "part0.nc"), digest)
    assert input_digest(str(tmp_path / "part0.nc")) == input_digest(plan.residual_source())
    with pytest.raises(ConfigError, match="matches no file"):
        _plan(residuals=str(tmp_path / "none*.nc")).residual_source()


@pytest.mark.parametrize(("chunks", "copies"), [({"station": 1}, False), ({"time": 24}, True)])
def test_an_input_is_copied_only_when_a_station_reads_more_than_a_batch(tmp_path, chunks, copies):
    ds, _ = generate_fleet(seed=3, n_stations=4, days=10, storm_station=None)
    path = tmp_path / "fleet.nc"
    sizes = {"station": 4, "time": ds.sizes["time"]} | chunks
    enc = {"residual": {"chunksizes": (sizes["station"], sizes["time"])}}
    ds.transpose("station", "time").to_netcdf(path, encoding=enc)
    plan = _plan(residuals=str(path), psd={"batch_size": 2})
    assert plan.stations() == [str(s) for s in ds["station"].values]
    assert plan.copies_input() is copies
    wc = SimpleNamespace(run="", batch="00001")
    assert plan.residual_store(wc) == ("results/data/residuals.nc" if copies else str(path))
    assert plan.batch_members(wc) == plan.stations()[2:]
    assert ("validated_copy" in plan.validation_outputs()) is copies
    assert (
        not plan.simulates() and plan.validation_input(wc) == str(path) and "synthetic" not in plan.validation_outputs()
    )
    assert plan.rule_settings("validate_residuals")["synthetic"] == {}  # a user's file: no synthetic key reruns it


def test_measured_delays_give_one_run_per_model_and_parsing_groups(tmp_path):
    days = write_sinex_days(tmp_path, network(3, 3, 300.0, seed=1))
    plan = _plan(ztd={"files": [str(tmp_path / "*.TRO.gz")], "models": ["mops", "gpt2w"], "group_mb": 1e-6})
    assert plan.from_ztd() and plan.stations() == ["S000", "S001", "S002"]
    assert [r[:2] for r in plan.runs()] == [("mops", "results/mops/"), ("gpt2w", "results/gpt2w/")]
    assert plan.run_values() == ["mops/", "gpt2w/"]
    assert plan.ztd_group_labels() == ["00000", "00001", "00002"]  # one day's file a job at this size
    assert plan.ztd_group_files(SimpleNamespace(group="00001")) == [str(days[1])]
    rows = plan.ztd_batch_rows(SimpleNamespace(batch="00000"))  # network files: every group holds every station
    assert rows == [f"results/ztd/parsed/{g}.parquet" for g in plan.ztd_group_labels()]
    assert plan.batch_store(SimpleNamespace(run="mops/", batch="00000")) == "results/residuals/mops/00000.nc"


def test_each_rule_gets_only_the_keys_it_reads():
    plan = _plan(ztd={"pressure_range_hpa": {"S000": [800, 1000], "S099": [900, 1000]}}, psd={"batch_size": 2})
    assert set(plan.fit_settings()) & {"margin_db", "coverage", "coverage_strict", "groups"} == set()
    assert set(plan.psd_settings()) == {"estimator", "pad_factor", "confidence"}
    assert "group_mb" not in plan.model_settings()["ztd"] and "groups" not in plan.model_settings()["bound"]
    assert set(plan.imu_settings("psd", "allan")) == {"psd", "allan"}
    screen = plan.ztd_batch_screen(SimpleNamespace(batch="00000"))  # S000 and S001
    assert screen["pressure_range_hpa"] == {"S000": [800, 1000]}
    assert _plan(cache={"enabled": True, "dir": "my_cache"}).cache_dir() == "my_cache"
    assert _plan(cache={"enabled": False, "dir": "my_cache"}).cache_dir() == ""


def test_bad_inputs_are_the_plans_error_naming_the_key(tmp_path):
    config = settings({"ztd": {"files": [str(tmp_path / "none*.TRO")]}})
    with pytest.raises(ConfigError, match="ztd.files"):
        Plan(config).ztd_files()
    with pytest.raises(RuntimeError, match=r"config ztd.files: .* match no file"):
        Plan(config, error=RuntimeError).stations()
    (tmp_path / "a").mkdir()
    for d in ("a", "."):
        (tmp_path / d / "rec.nc").write_bytes(b"")
    imu = Plan(settings({"imu": {"recordings": [str(tmp_path / "rec.nc"), str(tmp_path / "a" / "rec.nc")]}}))
    with pytest.raises(ConfigError, match="two recordings named 'rec'"):
        imu.imu_recordings()
    assert list(_plan().imu_recordings())[:1] == ["synthetic_00"]


def test_the_run_directory_takes_one_run_and_no_outward_link(tmp_path):
    handle, removed = lock_run_directory(tmp_path)
    assert removed == [] and "pid" in (tmp_path / ".snakemake/tropobound.lock").read_text()
    assert lock_run_directory(tmp_path) == (handle, [])  # this process holds it: its handle back
    other = subprocess.run(  # another process is refused, told who holds it
        [
            sys.executable,
            "-c",
            f"from tropobound.runs import lock_run_directory; lock_run_directory({str(tmp_path)!r})",
        ],
        capture_output=True,
        text=True,
    )
    assert other.returncode != 0 and "another Snakemake run is working" in other.stderr and "pid" in other.stderr
    handle.close()
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "out").symlink_to(tmp_path.parent)
    with pytest.raises(RunDirectoryError, match="point outside it"):
        lock_run_directory(tmp_path)


def test_the_plan_answers_once_per_dag_build():
    plan = _plan()
    assert plan.batches() is plan.batches() and plan.stations() is plan.stations()
    assert np.all(np.diff([int(b) for b in plan.batch_labels()]) == 1)


#: A key that names input files, or decides which files a rule reads (``imu.in_report``): an edit reruns
#: what reads them, as Snakemake plans from the files; no params are compared for it here.
INPUT = None

#: The rules that keep results in the cache (tropobound.cache), whose params name it.
CACHED = {"bound_groups", "fit_bound", "guarantee", "psd_batch", "report", "report_figures", "verify", "verify_batch"}

#: Each schema key -> the rules whose params change when it is edited (Snakemake reruns those, and what
#: depends on their outputs). The fit's provenance (``model_settings``) records every key that shapes the
#: model; a batch's stations follow ``psd.batch_size`` and the record's length.
RERUNS = {
    "residuals": INPUT,
    "variable": {"export_model", "fit_bound", "psd_batch", "report_figures", "validate_residuals", "verify_batch"},
    "ztd.files": INPUT,
    "ztd.stations_csv": {"fit_bound"},
    "ztd.models": {"fit_bound"},
    "ztd.gpt2w_grid": {"fit_bound", "ztd_residuals"},
    "ztd.pressure_range_hpa": {"fit_bound", "ztd_grid"},
    "ztd.barometer_faults": {"fit_bound", "ztd_grid"},
    "ztd.outlier_k": {"fit_bound", "ztd_grid"},
    "ztd.plausible_m": {"fit_bound", "ztd_grid"},
    "ztd.group_mb": set(),
    "synthetic.seed": {"validate_residuals"},
    "synthetic.n_stations": {"validate_residuals", "verify_batch"},
    "synthetic.year": {"validate_residuals"},
    "synthetic.sample_interval_s": {"validate_residuals"},
    "synthetic.days": {"psd_batch", "validate_residuals", "ztd_grid"},
    "window.T1_s": {"fit_bound", "psd_batch", "validate_residuals"},
    "window.T2_s": {"fit_bound", "psd_batch", "validate_residuals"},
    "psd.estimator": {"fit_bound", "psd_batch"},
    "psd.pad_factor": {"fit_bound", "psd_batch"},
    "psd.confidence": {"fit_bound", "psd_batch"},
    "psd.batch_size": {"psd_batch", "ztd_grid"},
    "psd.threads": set(),
    "segmentation.method": {"fit_bound", "psd_batch"},
    "segmentation.block_s": {"fit_bound", "psd_batch"},
    "segmentation.min_corr_times": {"fit_bound", "psd_batch"},
    "segmentation.min_length_T2": {"fit_bound", "psd_batch"},
    "classification.fault_block_s": {"fit_bound", "psd_batch"},
    "classification.fault_min_step_m": {"fit_bound", "psd_batch"},
    "classification.fault_k_sigma": {"fit_bound", "psd_batch"},
    "classification.fault_method": {"fit_bound", "psd_batch"},
    "classification.fault_glr_block_s": {"fit_bound", "psd_batch"},
    "classification.fault_glr_threshold": {"fit_bound", "psd_batch"},
    "classification.fault_edge_k_sigma": {"fit_bound", "psd_batch"},
    "classification.fault_max_duration_s": {"fit_bound", "psd_batch"},
    "classification.wss_trend_t": {"fit_bound", "psd_batch"},
    "classification.eq3_max_ratio": {"fit_bound", "psd_batch"},
    "classification.unstable_cost_ratio": {"fit_bound", "psd_batch"},
    "validation.min_valid_factor": {"fit_bound", "validate_residuals"},
    "validation.max_abs_m": {"fit_bound", "validate_residuals"},
    "validation.max_robust_sd_m": {"fit_bound", "validate_residuals"},
    "validation.min_robust_sd_m": {"fit_bound", "validate_residuals"},
    "verify.allow_violation": {"guarantee"},
    "bound.model": {"bound_groups", "fit_bound"},
    "bound.tau_criterion": {"bound_groups", "fit_bound"},
    "bound.tau_s": {"bound_groups", "fit_bound"},
    "bound.tau_grid.min_s": {"bound_groups", "fit_bound"},
    "bound.tau_grid.max_s": {"bound_groups", "fit_bound"},
    "bound.tau_grid.n": {"bound_groups", "fit_bound"},
    "bound.coverage": {"bound_groups", "fit_bound"},
    "bound.coverage_strict": {"fit_bound"},
    "bound.confidence": {"bound_groups", "fit_bound"},
    "bound.tail.per_sqrt_n": {"bound_groups", "fit_bound"},
    "bound.tail.min_exceedances": {"bound_groups", "fit_bound"},
    "bound.tail.max_shape": {"bound_groups", "fit_bound"},
    "bound.margin_db": {"bound_groups", "fit_bound"},
    "bound.groups.by": {"bound_groups", "psd_batch"},
    "bound.groups.edges": {"bound_groups"},
    "bound.groups.column": {"bound_groups"},
    "bound.groups.seasons": {"bound_groups", "psd_batch"},
    "bound.groups.pooled": {"bound_groups"},
    "bound.groups.pool_alpha": {"bound_groups"},
    "bound.filter.interval_s": {"bound_groups", "export_model", "fit_bound"},
    "bound.filter.sigma_range_m": {"bound_groups", "export_model", "fit_bound"},
    "bound.filter.mission_s": {"bound_groups", "export_model", "fit_bound"},
    "coverage.by_year": {"bound_groups", "fit_bound"},
    "monitor.model": INPUT,
    "monitor.confidence": {"monitor_check"},
    "export.dt_s": {"export_model"},
    "export.imu_horizon_s": {"export_imu"},
    "export.imu_fix_s": {"export_imu"},
    "report.closest_stations": {"report_figures"},
    "report.per_page": {"report_figures"},
    "dask.scheduler": set(),
    "cache.enabled": CACHED,
    "cache.dir": CACHED,
    "cache.max_mb": {"report"},
    "imu.recordings": INPUT,
    "imu.variable": {"export_imu", "imu_model", "imu_spectra"},
    "imu.channel_units": {"export_imu", "imu_model", "imu_spectra"},
    "imu.datasheet": {"imu_model"},
    "imu.mat.variables": {"export_imu", "imu_model", "imu_spectra"},
    "imu.mat.rate_hz": {"export_imu", "imu_model", "imu_spectra"},
    "imu.in_report": INPUT,
    "imu.threads": set(),
    "imu.limits.max_gyro_rad_s": {"export_imu", "imu_model", "imu_spectra"},
    "imu.limits.max_accel_m_s2": {"export_imu", "imu_model", "imu_spectra"},
    "imu.limits.max_interval_s": {"export_imu", "imu_model", "imu_spectra"},
    "imu.limits.gravity_range": {"export_imu", "imu_model", "imu_spectra"},
    "imu.synthetic.seed": {"imu_simulate"},
    "imu.synthetic.n_recordings": {"imu_simulate"},
    "imu.synthetic.hours": {"imu_simulate"},
    "imu.synthetic.rate_hz": {"imu_simulate"},
    "imu.psd.method": {"imu_model", "imu_spectra"},
    "imu.psd.segments": {"imu_model", "imu_spectra"},
    "imu.psd.bins_per_decade": {"imu_model", "imu_spectra"},
    "imu.psd.confidence": {"imu_model", "imu_spectra"},
    "imu.allan.min_clusters": {"imu_model", "imu_spectra"},
    "imu.bound.tau_grid.min_s": {"imu_model"},
    "imu.bound.tau_grid.max_s": {"imu_model"},
    "imu.bound.tau_grid.n": {"imu_model"},
    "imu.bound.max_lines": {"imu_model"},
    "imu.bound.coverage": {"imu_model"},
    "imu.bound.coverage_strict": {"imu_model"},
    "imu.bound.confidence": {"imu_model"},
    "imu.bound.line_tolerance": {"imu_model"},
    "imu.bound.lift": {"imu_model"},
    "imu.bound.margin_db": {"imu_model"},
}


def _schema_keys() -> dict[str, dict]:
    """Every leaf key of the configuration's schema, dotted, with its schema."""
    import json

    from tropobound.config import SCHEMA

    def leaves(node, prefix=""):
        if not node.get("properties"):
            return {prefix: node}
        return {
            k: v
            for name, sub in node["properties"].items()
            for k, v in leaves(sub, f"{prefix}.{name}".lstrip(".")).items()
        }

    return leaves(json.loads(SCHEMA.read_text()))


def _params(plan: Plan, rule: str):
    """A rule's params as a job of the default run sees them (functions of the wildcards called)."""
    wildcards = SimpleNamespace(run="", batch="00000", group="00000")
    try:
        params = plan.rule_settings(rule)
    except (ConfigError, InputError) as exc:
        return type(exc).__name__
    out = {}
    for name, value in params.items():
        try:
            out[name] = value(wildcards) if callable(value) else value
        except (ConfigError, InputError, IndexError, KeyError) as exc:
            out[name] = type(exc).__name__
    return out


#: The configuration the keys are edited from: a small default fleet with season groups on (so that the
#: groups' own keys have something to change).
BASE = {"synthetic": {"n_stations": 60}, "bound": {"groups": {"by": "season"}}}

#: Edits where "a different value of the same kind" would not be a valid one.
EDITS = {
    "psd.batch_size": 7,
    "bound.groups.by": "latitude",
    "bound.groups.edges": [-90.0, 0.0, 90.0],
    "bound.groups.seasons": {"wet": [6, 7, 8, 9], "dry": [10, 11, 12, 1, 2, 3, 4, 5]},
    "bound.groups.pooled": False,
    "bound.groups.pool_alpha": 0.1,
}


def _edited(value, schema: dict):
    """A different value of the same kind (of the schema's type when the value is unset)."""
    if value is None:
        kinds = str(schema.get("type", "")) + str(schema.get("oneOf", "")) + str(schema.get("anyOf", ""))
        return 400 if ("number" in kinds or "integer" in kinds) else "edited"
    if isinstance(value, bool):
        return not value
    if isinstance(value, int | float):
        return 2 * value + 1
    if isinstance(value, str):
        return value + "_edited"
    if isinstance(value, list):
        return [*value, value[-1]] if value else ["edited"]
    if isinstance(value, dict):
        return {**value, "S000": [1, 2]}
    raise TypeError(f"no edit for {value!r}")


def edited_config(config: dict, key: str, schema: dict) -> tuple[dict, object]:
    """A copy of ``config`` with the dotted ``key`` edited (:data:`EDITS`, else :func:`_edited`), and the new value.

    A section that is unset (``bound.groups: null``) becomes a mapping holding the edited key.
    """
    import copy

    out = copy.deepcopy(config)
    *path, last = key.split(".")
    node = out
    for part in path:
        node[part] = node.get(part) or {}
        node = node[part]
    node[last] = EDITS[key] if key in EDITS else _edited(node.get(last), schema)
    return out, node[last]


def test_every_schema_key_reruns_only_the_rules_that_read_it():
    """Edit each key of the schema in turn: the rules whose params change are the ones the table names, and a
    key that says only how the work is run (threads, the scheduler, parsing group sizes) changes none."""
    keys = _schema_keys()
    assert sorted(keys) == sorted(RERUNS), set(keys) ^ set(RERUNS)
    base_config = settings(BASE)
    base = Plan(base_config)
    before = {rule: _params(base, rule) for rule in RULES_WITH_SETTINGS}
    for key, schema in keys.items():
        if RERUNS[key] is INPUT:
            continue
        config, _ = edited_config(base_config, key, schema)
        plan = Plan(config)
        changed = {rule for rule in RULES_WITH_SETTINGS if _params(plan, rule) != before[rule]}
        assert changed == RERUNS[key], key
    assert {k for k, rules in RERUNS.items() if rules == set()} >= {"psd.threads", "dask.scheduler", "imu.threads"}
