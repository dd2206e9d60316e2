"""The monitor (stages.monitor): new data judged against a deployed bound, its false-alarm rate and its power."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tropobound.errors import ConfigError, InputError
from tropobound.noise.models import FOGM, model_components
from tropobound.plan import deployed_model_path
from tropobound.stages.monitor import (
    check_matches,
    exceedances,
    judge_station,
    monitor_segments,
    monitor_summary,
    read_deployed,
    verdict_message,
)
from tropobound.stages.spectra import SpectralParams, batch_spectra
from tropobound.synthetic.fleet import generate_fleet

DT = 300.0
T1, T2 = 6 * 3600.0, 12 * 3600.0
SIGMA, TAU = 0.05, 3600.0


def deployed(sigma: float = SIGMA, tau: float = TAU, **over) -> dict:
    """A fleet_model.json record of a FOGM bound fitted with this module's window and estimator."""
    return {
        "model": "fogm",
        "components": model_components(FOGM(sigma, tau)),
        "sigma_m": sigma,
        "tau_s": tau,
        "window_T1_s": T1,
        "window_T2_s": T2,
        "estimator": "prewhitened",
        "psd_convention": "two-sided",
        "psd_units": "m2 Hz-1",
        "sample_interval_s": DT,
    } | over


def spectra_at_the_bound(n: int, days: float, seed: int, scale: float = 1.0, tau: float = TAU):
    """Stations whose errors are the bound's own FOGM (the worst case that still follows the model), times ``scale``."""
    ds, _ = generate_fleet(
        seed=seed,
        n_stations=n,
        days=days,
        sigma_range_m=(SIGMA, SIGMA),
        tau_range_s=(tau, tau),
        white_range_m=(0.0, 0.0),
        seasonal_fraction=0.0,
        gap_fraction_range=(0.0, 0.02),
        outage_fraction=0.0,
        storm_station=None,
    )
    ds["residual"] = ds["residual"] * scale
    ds.attrs["sample_interval_s"] = DT
    params = SpectralParams(T1=T1, T2=T2)  # one segment per station (segmentation "none")
    return batch_spectra(ds, params, threads=2)


@pytest.fixture(scope="module")
def at_the_bound():
    return spectra_at_the_bound(240, days=20, seed=5)


@pytest.mark.parametrize("confidence", [0.9, 0.99])
def test_false_alarms_of_stations_that_follow_the_model_stay_below_the_stated_rate(at_the_bound, confidence):
    """Monte Carlo: 240 stations drawn from the bound's own FOGM; the share raising an alarm is at most
    1 - confidence (within two binomial standard errors)."""
    seg = monitor_segments(at_the_bound, deployed(), confidence)
    assert set(seg["verdict"]) == {"within"} | ({"exceeds"} & set(seg["verdict"]))
    rate = seg.groupby("station")["verdict"].apply(lambda v: (v == "exceeds").any()).mean()
    alpha = 1 - confidence
    assert rate <= alpha + 2 * np.sqrt(alpha * (1 - alpha) / len(at_the_bound))


def test_stations_scaled_by_two_are_caught():
    """Power: the same population with its errors doubled (PSD +6 dB) exceeds, station after station."""
    seg = monitor_segments(spectra_at_the_bound(20, days=20, seed=6, scale=2.0), deployed(), 0.99)
    assert (seg["verdict"] == "exceeds").all()
    assert (seg["lower_excess_db"] > 0).all() and (seg["excess_db"] > seg["lower_excess_db"]).all()
    table = exceedances(seg)
    assert list(table.columns) == [
        "station",
        "segment",
        "start",
        "end",
        "worst_frequency_hz",
        "excess_db",
        "lower_excess_db",
    ]
    assert len(table) == 20


def test_the_per_test_level_is_bonferroni_over_segments_and_frequencies(at_the_bound):
    ds = at_the_bound[0]
    row = judge_station(ds, deployed(), 0.99)
    assert row["lower_confidence"].iloc[0] == pytest.approx(1 - 0.01 / ds.sizes["frequency"])
    two = ds.isel(segment=[0, 0]).assign_coords(segment=[0, 1])
    assert judge_station(two, deployed(), 0.99)["lower_confidence"].iloc[0] == pytest.approx(
        1 - 0.01 / (2 * ds.sizes["frequency"])
    )


def test_a_record_shorter_than_ten_deployed_correlation_times_is_too_short_to_judge(at_the_bound):
    """20 days against a deployed tau of 3 days: 10 tau = 30 days; too short, never passed."""
    seg = judge_station(at_the_bound[0], deployed(tau=3 * 86400.0), 0.99)
    assert list(seg["verdict"]) == ["too_short"] and seg["lower_excess_db"].isna().all()
    summary = monitor_summary(seg, deployed(tau=3 * 86400.0), "m.json", 0.99)
    assert summary["too_short_stations"] == [str(at_the_bound[0]["station"].values)]
    assert summary["passed"] and summary["segments_by_verdict"]["too_short"] == 1


def test_faults_and_unstable_segments_are_reported_not_judged(at_the_bound):
    ds = at_the_bound[0].copy()
    ds["category"] = ("segment", np.array(["fault"]))
    assert list(judge_station(ds, deployed(), 0.99)["verdict"]) == ["fault"]
    ds["category"] = ("segment", np.array(["unstable"]))
    seg = judge_station(ds, deployed(), 0.99)
    assert list(seg["verdict"]) == ["unstable"]
    s = monitor_summary(seg, deployed(), "m.json", 0.99)
    assert s["unstable_stations"] == [str(ds["station"].values)] and s["passed"]
    message, passed = verdict_message({"results/monitor/summary.json": s})
    assert passed and "unstable segments (not judged)" in message


def test_the_verdict_names_every_exceeding_station():
    seg = monitor_segments(spectra_at_the_bound(3, days=20, seed=7, scale=2.0), deployed(), 0.99)
    s = monitor_summary(seg, deployed(), "deployed.json", 0.99)
    message, passed = verdict_message({"results/monitor/summary.json": s})
    assert not passed and s["exceeding_stations"] == ["S000", "S001", "S002"]
    assert "3 EXCEED the deployed bound: S000, S001, S002" in message


@pytest.mark.parametrize(
    "key, value, setting",
    [
        ("window_T1_s", 64800.0, "window.T1_s"),
        ("estimator", "direct", "psd.estimator"),
        ("sample_interval_s", 30.0, "sample interval"),
        ("psd_units", "cm2 Hz-1", "psd_units"),
    ],
)
def test_a_model_estimated_otherwise_is_a_clear_error(at_the_bound, key, value, setting):
    with pytest.raises(InputError, match=f"deployed.json.*{key}.*{setting}" if key != "psd_units" else "psd_units"):
        check_matches(deployed(**{key: value}), "deployed.json", at_the_bound[0].attrs)
    check_matches(deployed(), "deployed.json", at_the_bound[0].attrs)  # the matching one passes


def test_read_deployed_names_the_file(tmp_path):
    bad = tmp_path / "model.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="model.json.*not a readable model JSON"):
        read_deployed(bad)
    bad.write_text(json.dumps({"sigma_m": 0.1}))
    with pytest.raises(InputError, match="not a tropobound fleet model.*components"):
        read_deployed(bad)
    good = tmp_path / "good.json"
    good.write_text(json.dumps(deployed()))
    assert read_deployed(good)["tau_s"] == TAU


def test_the_deployed_model_may_not_be_one_of_the_runs_results(tmp_path):
    (tmp_path / "results" / "model").mkdir(parents=True)
    inside = tmp_path / "results" / "model" / "fleet_model.json"
    inside.write_text("{}")
    with pytest.raises(ConfigError, match="copy the deployed model out of results/"):
        deployed_model_path("results/model/fleet_model.json", run_dir=tmp_path)
    with pytest.raises(ConfigError, match="no deployed model"):
        deployed_model_path(None, run_dir=tmp_path)
    (tmp_path / "deployed.json").write_text("{}")
    assert deployed_model_path("deployed.json", run_dir=tmp_path) == "deployed.json"


def test_the_monitor_keeps_only_the_worst_exceeding_stations_for_its_page(tmp_path):
    """Memory stays bounded however many stations exceed: the datasets kept for the page are the ``keep``
    stations whose lower limit exceeds most; the table still has every segment."""
    from tropobound.io.products import write_psd_bundle
    from tropobound.stages.monitor import monitor_fleet, stations_of_bundles

    spectra = spectra_at_the_bound(6, days=20, seed=8, scale=2.0)
    write_psd_bundle(spectra[:3], tmp_path / "a.nc", batch="a")
    write_psd_bundle(spectra[3:], tmp_path / "b.nc", batch="b")
    res = monitor_fleet(stations_of_bundles([tmp_path / "a.nc", tmp_path / "b.nc"]), deployed(), "m.json", 0.99, keep=2)
    seg, positions, kept = res.segments, res.positions, res.exceeding
    assert len(seg) == 6 and (seg["verdict"] == "exceeds").all() and len(positions) == 6
    assert sorted(kept) == sorted(seg.nlargest(2, "lower_excess_db")["station"])
