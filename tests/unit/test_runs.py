"""The run a directory holds (tropobound.runs): its record, reruns of it, and one data source per directory."""

from __future__ import annotations

import pytest
import yaml

from tropobound.runs import RECORD, data_source, read_record, recorded_arguments, replace_earlier_run, write_record

CONFIG = {"residuals": "mine.nc", "variable": "residual", "ztd": {"files": []}, "synthetic": {"n_stations": 100}}


def test_the_record_round_trips_and_names_the_snakefile(tmp_path):
    assert read_record(tmp_path) is None
    write_record(CONFIG, "Snakefile", tmp_path)
    rec = read_record(tmp_path)
    assert rec["config"] == CONFIG and rec["snakefile"].endswith("Snakefile") and rec["version"]
    assert yaml.safe_load((tmp_path / RECORD / "config.yaml").read_text()) == CONFIG


def test_data_sources_differ_by_input_not_by_settings():
    assert data_source(CONFIG) == data_source(CONFIG | {"window": {"T1_s": 1}})
    assert data_source(CONFIG) != data_source(CONFIG | {"residuals": "other.nc"})
    synthetic = CONFIG | {"residuals": ""}
    assert data_source(synthetic) != data_source(synthetic | {"synthetic": {"n_stations": 10}})
    ztd = CONFIG | {"residuals": "", "ztd": {"files": ["a.plt"], "models": ["mops"], "stations_csv": "s.csv"}}
    assert "ztd" in data_source(ztd) and "synthetic" not in data_source(ztd)


def test_a_run_on_other_data_replaces_the_earlier_outputs_but_the_cache(tmp_path):
    for p in ("results/model/fleet_model.json", "results/psd/stations.csv", "results/cache/x/blob"):
        (tmp_path / p).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / p).write_text("x")
    assert replace_earlier_run(CONFIG, tmp_path) == ""  # no record: nothing to compare with
    write_record(CONFIG, "Snakefile", tmp_path)
    assert replace_earlier_run(CONFIG | {"window": {}}, tmp_path, keep=("results/cache",)) == ""
    said = replace_earlier_run(CONFIG | {"residuals": "other.nc"}, tmp_path, keep=("results/cache",))
    assert "held a run of residuals 'mine.nc'" in said and "residuals 'other.nc'" in said and "--directory" in said
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == ["cache", "run"]
    assert (tmp_path / "results/cache/x/blob").exists()


@pytest.mark.parametrize(
    ("args", "snakefile_here", "always", "want"),
    [
        ([], False, False, ["--snakefile", "SF", "--configfile", "results/run/config.yaml"]),
        ([], True, False, []),  # the project's own directory: a plain run is the configured one
        ([], True, True, ["--configfile", "results/run/config.yaml"]),  # a rerun reruns the recorded run
        (["--configfile", "x.yaml"], False, True, []),  # the user's own choice wins
        (["-s", "Snakefile"], False, True, []),
    ],
)
def test_recorded_arguments(tmp_path, args, snakefile_here, always, want):
    write_record(CONFIG, tmp_path / "SF", tmp_path)
    if snakefile_here:
        (tmp_path / "Snakefile").write_text("")
    got = recorded_arguments(args, tmp_path, always=always)
    assert [str(tmp_path / "SF") if a == "SF" else a for a in want] == got
