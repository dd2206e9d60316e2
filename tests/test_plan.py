"""The workflow's plan (tropobound.plan.Plan) on small inputs, without Snakemake: runs, batches, resources,
targets, the keys each rule reads, and the run directory's lock (tropobound.runs)."""

from types import SimpleNamespace

import numpy as np
import pytest

from tropobound.config import settings
from tropobound.errors import ConfigError
from tropobound.plan import AUTO_BATCH, SYNTHETIC_INPUT, Plan
from tropobound.runs import RunDirectoryError, lock_run_directory
from tropobound.synthetic.fleet import generate_fleet
from tropobound.synthetic.products import network, write_sinex_days


def _plan(**overrides) -> Plan:
    return Plan(settings(overrides))


@pytest.mark.parametrize(
    ("n", "batch", "psd_jobs", "verify_jobs"), [(100, 20, 5, 1), (1000, 63, 16, 8), (10000, 256, 40, 40)]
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
    with pytest.raises(RunDirectoryError, match="another Snakemake run is working"):
        lock_run_directory(tmp_path)
    handle.close()
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "out").symlink_to(tmp_path.parent)
    with pytest.raises(RunDirectoryError, match="point outside it"):
        lock_run_directory(tmp_path)


def test_the_plan_answers_once_per_dag_build():
    plan = _plan()
    assert plan.batches() is plan.batches() and plan.stations() is plan.stations()
    assert np.all(np.diff([int(b) for b in plan.batch_labels()]) == 1)
