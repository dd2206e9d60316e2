"""Tight as well as safe: the calibrated bound on new stations, the price of each step, the filter's criterion."""

import numpy as np
import pandas as pd
import pytest
import test_coverage
import xarray as xr

import tropobound
from tropobound.config_types import section
from tropobound.errors import ConfigError
from tropobound.noise.kalman import check_coordinates, gnss_example, mission_variances, riccati
from tropobound.noise.models import FOGM, SumModel, WhiteNoise
from tropobound.stages.fit import conservatism_steps, criteria_compared, fit_bound_model
from tropobound.synthetic.population import (
    Population,
    against_truth,
    draw_population,
    draw_stations,
    held_out_scores,
)

DT = 300.0
BOUND = test_coverage.BOUND.model_copy(
    update={"filter": section("bound.filter", {"interval_s": None, "sigma_range_m": 0.05, "mission_s": 6 * 3600.0})}
)


@pytest.mark.parametrize("model", [FOGM(0.08, 5 * 3600.0), SumModel((WhiteNoise(0.3), FOGM(0.05, 2 * 3600.0)))])
def test_mission_variances_are_the_riccati_recursions_last_covariance(model):
    ex = gnss_example(model, DT)
    K, P = riccati(ex.design, 72)
    direct = check_coordinates(ex, K[-1], P[-1])[ex.check_tropo_index, ex.check_tropo_index]
    (batched,) = mission_variances([model], DT, 72 * DT, 0.05)
    assert batched == pytest.approx(direct, rel=1e-12)


@pytest.mark.slow
def test_the_filter_criterion_predicts_no_more_than_the_others_and_still_bounds():
    f = np.linspace(0, 0.5 / DT, 300)
    env = FOGM(0.05, 3 * 3600.0).sampled_psd(f, DT) + FOGM(0.03, 20 * 3600.0).sampled_psd(f, DT)
    rows = {r["criterion"]: r for r in criteria_compared(env, f, DT, BOUND)}
    best = rows["min_predicted_variance"]["predicted_sd_m"]
    assert best <= rows["min_sigma"]["predicted_sd_m"] * (1 + 1e-9)
    assert best <= rows["min_log_excess"]["predicted_sd_m"] * (1 + 1e-9)
    fit = fit_bound_model(env, f, DT, BOUND.model_copy(update={"tau_criterion": "min_predicted_variance"}), "fogm")
    assert fit.criterion == "min_predicted_variance" and fit.tau == pytest.approx(
        rows["min_predicted_variance"]["tau_s"]
    )
    assert np.all(fit.model.sampled_psd(f, DT) >= env * (1 - 1e-9))
    # the refined choice is the best of the frontier's continuum: no tau of a dense scan predicts less
    from tropobound.noise.bound import min_sigma
    from tropobound.stages.fit import filter_variances

    g = BOUND.tau_grid
    dense = np.geomspace(g.min_s, g.max_s, 4000)
    sigmas = [min_sigma(env, f, DT, float(t)) for t in dense]
    scan = filter_variances(pd.DataFrame({"tau_s": dense, "sigma_m": sigmas}), DT, BOUND)
    chosen = filter_variances(pd.DataFrame({"tau_s": [fit.tau], "sigma_m": [fit.sigma]}), DT, BOUND)[0]
    assert chosen <= scan.min() * (1 + 1e-6)
    for_filter = BOUND.model_copy(update={"tau_criterion": "min_predicted_variance"})
    white = fit_bound_model(env, f, DT, for_filter, "fogm_white")
    assert white.criterion == "min_predicted_variance" and np.all(white.model.sampled_psd(f, DT) >= env * (1 - 1e-7))


def test_each_conservative_step_is_priced_in_sigma():
    f = np.linspace(0, 0.5 / DT, 200)
    est = FOGM(0.05, 3 * 3600.0).sampled_psd(f, DT)
    env = xr.Dataset(
        {"envelope": ("frequency", 2 * est), "estimate_envelope": ("frequency", est)}, coords={"frequency": f}
    )
    fitted = fit_bound_model(2 * est, f, DT, BOUND, "fogm")
    steps = conservatism_steps(env, DT, BOUND, fitted, 0.95, calibration_db=1.0, margin_db=2.0)
    assert [s["step"].split()[0] for s in steps] == ["the", "envelope", "calibrated", "fixed"]
    paper = fit_bound_model(est, f, DT, BOUND, "fogm").sigma
    assert steps[0]["sigma_m"] == pytest.approx(paper) and steps[0]["sigma_ratio"] == 1.0
    assert steps[1]["sigma_ratio"] == pytest.approx(np.sqrt(2), rel=1e-6)  # twice the PSD: sqrt 2 in sigma
    assert steps[2]["sigma_m"] == pytest.approx(steps[1]["sigma_m"] * 10 ** (1 / 20))
    assert steps[3]["sigma_m"] == pytest.approx(steps[1]["sigma_m"] * 10 ** (3 / 20))
    only = conservatism_steps(env.drop_vars("estimate_envelope"), DT, BOUND, fitted, 0.0, 0.0, 0.0)
    assert len(only) == 1 and only[0]["sigma_m"] == pytest.approx(fitted.sigma)
    from tropobound.stages.fit import inflated

    lifted = inflated(fitted, 1.5, 2 * est, f, DT)  # the candidate as fleet_model hands it over: lifted
    steps = conservatism_steps(env.drop_vars("estimate_envelope"), DT, BOUND, lifted, 0.0, 1.5, 0.0)
    assert steps[0]["sigma_m"] == pytest.approx(fitted.sigma) and steps[1]["sigma_m"] == pytest.approx(lifted.sigma)


@pytest.mark.parametrize(
    ("old", "says"),
    [
        ({"bound": {"inflation": "cross_validated"}}, "bound.coverage"),
        ({"coverage": {"folds": 5}}, "one station"),
        ({"imu": {"bound": {"inflation": 1.0}}}, "imu.bound.coverage"),
    ],
)
def test_a_retired_key_is_refused_with_what_replaced_it(old, says):
    with pytest.raises(ConfigError, match=says):
        tropobound.settings(old)


@pytest.mark.slow
def test_the_default_reaches_its_coverage_on_new_stations_of_a_population():
    """The library's defaults fitted on one draw of a population, checked on a second draw of new stations
    (the pipeline's own estimates): the share under the bound is at least the level less two binomial SEs."""
    cfg = {"window": {"T1_s": 3 * 3600.0, "T2_s": 6 * 3600.0}, "bound": {"coverage": 0.9}}
    pops = [
        Population(sigma_range_m=(0.02, 0.05), tau_range_s=(1800.0, 7200.0), white_range_m=(0.0, 0.004)),
        Population(sigma_range_m=(0.01, 0.03), tau_range_s=(3600.0, 4 * 3600.0), seasonal_fraction=0.5),
    ]
    covered, reached = [], []
    for k in range(6):
        pop = pops[k % 2]
        fit_ds, _, _ = draw_stations(pop, 30, seed=100 + k, days=10, sample_interval_s=900.0)
        new_ds, _, _ = draw_stations(pop, 30, seed=200 + k, days=10, sample_interval_s=900.0)
        b = tropobound.fit_bound(fit_ds, config=cfg)
        reached.append(b.coverage["coverage_reached"])
        covered += list(held_out_scores(b.model, new_ds, cfg) <= 1e-9)
    assert min(reached) >= 0.9
    share = float(np.mean(covered))
    assert share >= 0.9 - 2 * np.sqrt(0.9 * 0.1 / len(covered)), share


@pytest.mark.slow
def test_the_default_is_within_1_25_of_the_truth_and_no_new_station_is_short_by_1_db():
    """Issue 24's done-when on populations of the generator's kind (FOGM and FOGM + white stations, a share slowly
    varying, 5 % unstable, gaps): the defaults (``bound.coverage: 0.95``) fitted on 50 stations of each of six random
    populations, checked against the known truth and on 50 new stations of the same population.

    Over these populations the median sigma is within 1.25 times the tightest FOGM covering every true windowed PSD,
    no new station's true PSD lies more than 1 dB above the bound, the new stations' estimates lie under it at the
    level asked (less two binomial standard errors), and the bound is never under the paper's (its floor).
    ``benchmarks/tightness.py`` measures the same over 200 populations of 100 stations."""
    dt, T1, T2, days = 900.0, 3 * 3600.0, 6 * 3600.0, 12.0
    cfg = {"window": {"T1_s": T1, "T2_s": T2}}
    ratios, worst, covered = [], [], []
    for seed in range(6):
        pop = draw_population(np.random.default_rng(seed))
        fit_ds, truth, unstable = draw_stations(pop, 50, seed=2 * seed + 1, days=days, sample_interval_s=dt)
        new_ds, new_truth, new_unstable = draw_stations(pop, 50, seed=2 * seed + 2, days=days, sample_interval_s=dt)
        b = tropobound.fit_bound(fit_ds, config=cfg)
        assert b.coverage["coverage_requested"] == 0.95 and b.inflation_db >= 0.0
        ratio, excess = against_truth(b, truth, unstable, new_truth, new_unstable, dt=dt, T1=T1, T2=T2, days=days)
        ratios.append(ratio)
        worst.append(float(excess.max()))
        covered += list(held_out_scores(b.model, new_ds, cfg) <= 1e-9)
    assert np.median(ratios) <= 1.25, ratios
    assert max(worst) <= 1.0, worst
    assert np.mean(covered) >= 0.95 - 2 * np.sqrt(0.95 * 0.05 / len(covered)), np.mean(covered)


def test_the_run_ends_with_each_models_coverage_claim(tmp_path):
    import json

    from tropobound.cli import model_summaries

    (tmp_path / "mops" / "model").mkdir(parents=True)
    record = {"model": "fogm", "sigma_m": 0.0925, "tau_s": 50040.0, "coverage_requested": 0.95}
    record |= {"coverage_reached": 0.549, "n_units": 5, "held_out": "station", "warnings": ["cannot be supported"]}
    record |= {"confidence": 0.95, "coverage_method": "largest"}
    (tmp_path / "mops" / "model" / "fleet_model.json").write_text(json.dumps(record))
    lines = model_summaries(tmp_path)
    assert (
        "sigma 9.25 cm, tau 13.90 h; coverage requested 95.0 %, reached 54.9 % of new stations' true PSDs " in lines[0]
    )
    assert "with 95.0 % confidence (largest; 5 station units held out)" in lines[0]
    assert lines[1] == "  warning: cannot be supported"


def test_a_tau_at_the_end_of_its_grid_is_said_with_the_key_to_widen():
    from tropobound.stages.fit import grid_edge_warning

    grid = section("imu.bound.tau_grid", {"min_s": 0.1, "max_s": 1e5, "n": 50})
    assert "lower end of imu.bound.tau_grid (min_s = 0.1 s)" in grid_edge_warning(0.1, grid, "imu.bound.tau_grid")
    assert "widen bound.tau_grid.max_s" in grid_edge_warning(1e5, grid, "bound.tau_grid")
    assert grid_edge_warning(3.7, grid, "bound.tau_grid") == ""
    f = np.linspace(0, 0.5 / DT, 200)
    env = FOGM(0.05, 5 * 86400.0).sampled_psd(f, DT)  # a tau beyond the grid's top: the fit is pinned there
    short = section("bound", BOUND.model_dump() | {"tau_grid": {"min_s": 600, "max_s": 86400.0, "n": 30}})
    fit = fit_bound_model(env, f, DT, short, "fogm")
    assert "upper end of bound.tau_grid" in grid_edge_warning(
        fit.tau, section("bound.tau_grid", {"min_s": 600, "max_s": 86400.0}), "bound.tau_grid"
    )


def test_an_imu_tau_at_its_grid_end_is_warned_only_where_the_fogm_is_used():
    from tropobound.stages.imu import attach_coverage

    grid = section("imu.bound.tau_grid", {"min_s": 0.1, "max_s": 1e5, "n": 50})
    q = {"quantisation": {"warning": ""}}
    model = {
        "channels": {
            "Accel. Y": {"tau_G_s": 0.1, "sigma_G": 0.0, **q},
            "Accel. Z": {"tau_G_s": 0.1, "sigma_G": 2e-3, **q},
        }
    }
    cov = {
        c: {"coverage_reached": 0.8, "confidence": 0.5, "n_units": 4, "warning": "", "lift_db": 1.0}
        for c in model["channels"]
    }
    cov["Accel. Y"]["warning"] = "0.95 cannot be reached"
    model = attach_coverage(model, cov, 0.95, grid)
    assert model["channels"]["Accel. Y"]["warnings"] == []  # no FOGM term: no tau_G to widen
    (edge,) = model["channels"]["Accel. Z"]["warnings"]
    assert edge.startswith("Accel. Z: tau_G = 0.1 s is at the lower end of imu.bound.tau_grid")
    assert model["warnings"] == ["0.95 cannot be reached", edge]
    assert (model["coverage_requested"], model["coverage_reached"], model["n_units"]) == (0.95, 0.8, 4)
    assert model["channels"]["Accel. Z"]["inflation_db"] == 1.0


def test_the_command_has_plain_help_and_a_version(capsys):
    from tropobound import __version__
    from tropobound.cli import main

    assert main(["--version"]) == 0 and capsys.readouterr().out.strip() == f"tropobound {__version__}"
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: tropobound COMMAND") and "``" not in out and "::" not in out
    assert main(["frobnicate"]) == 2 and "usage:" in capsys.readouterr().err
