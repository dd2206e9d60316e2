"""Population laws with known truth (synthetic.laws) and the calibration checked against them by Monte Carlo."""

import numpy as np
import pytest

from tropobound.noise.bound import min_sigma
from tropobound.spectral.psd import frequency_grid, max_lag_samples
from tropobound.synthetic.laws import LAWS, Law, Stations, check_fleet, draw, quantile_bound, true_psds

DT, T1, T2 = 900.0, 3 * 3600.0, 6 * 3600.0
F = frequency_grid(max_lag_samples(T2, DT), DT)
TAUS = np.geomspace(600.0, 1e6, 80)


def test_the_quantile_bound_of_one_station_repeated_is_its_tightest_fogm():
    one = Stations(np.full(50, 0.05), np.full(50, 7200.0), np.zeros(50), np.zeros(50))
    true = true_psds(one, DT, T1, T2)
    sigma, tau = quantile_bound(true, F, DT, 1e-2, TAUS)
    assert sigma == pytest.approx(min(min_sigma(true[0], F, DT, t) for t in TAUS), rel=1e-9)


def test_the_quantile_bound_leaves_out_the_share_it_is_asked_to():
    law = Law("two", ("uniform", 0.02, 0.02), ("loguniform", 3600.0, 3600.0), pareto_share=0.1, white_share=0)
    st = draw(law, 20000, np.random.default_rng(0))
    true = true_psds(st, DT, T1, T2)
    s_all, s_90 = quantile_bound(true, F, DT, [1e-9, 0.2], TAUS)[0]
    assert s_90 == pytest.approx(0.02, rel=0.02) and s_all > 2 * s_90  # 10 % heavy: 0.8 is the plain stations'


@pytest.mark.slow
@pytest.mark.parametrize("name", ["bounded", "lognormal"])
def test_the_stated_level_holds_for_the_fleet_with_its_confidence(name):
    """12 fleets of 100 stations: at 0.95 (order statistics) and 0.99 (the tail), the share of 20,000 new
    stations' true PSDs above the bound is at most 1 - level (within Monte Carlo error) in at least 95 % of
    fleets, less two binomial standard errors; the bound is never under the paper's."""
    rng = np.random.default_rng([7, list(LAWS).index(name)])
    new = true_psds(draw(LAWS[name], 20000, rng), DT, T1, T2)
    levels, fleets = (0.95, 0.99), 12
    res = [check_fleet(LAWS[name], new, levels, rng) for _ in range(fleets)]
    for j, level in enumerate(levels):
        p = 1 - level
        held = [r.exceedance[j] <= p + 2 * np.sqrt(p / new.shape[0]) for r in res]
        assert np.mean(held) >= 0.95 - 2 * np.sqrt(0.95 * 0.05 / fleets), (level, [r.exceedance[j] for r in res])
        assert all(r.sigma_m[j] >= r.paper_sigma_m for r in res)
    assert [r.method for r in res][0] == ("rank", "tail")


def test_a_workflow_fleets_true_scores_are_its_new_stations_needs_and_near_its_estimates():
    """The oracle's true scores (workflow_fleet) are the truth against the bound each unit was scored against: a
    new station identical to a unit that does not set the envelope needs exactly that unit's true score, and the
    Eq. 13 estimates' scores lie within their noise of the true ones."""
    from tropobound.config import settings
    from tropobound.config_types import section
    from tropobound.synthetic.fleet import generate_fleet
    from tropobound.synthetic.laws import fleet_parameters, workflow_fleet
    from tropobound.synthetic.population import windowed_truth

    law, seed, n, days = LAWS["bounded"], 11, 12, 40.0
    r = workflow_fleet(law, (0.95,), seed, n_stations=n, days=days)
    st = draw(law, n, np.random.default_rng(seed))
    _, truth = generate_fleet(seed, n, days=days, parameters=fleet_parameters(st), storm_station=None)
    cfg = section("", settings({}))
    w = cfg.window
    true = np.stack([windowed_truth(t, 300.0, w.T1_s, w.T2_s, days - 300.0 / 86400, cfg.psd.pad_factor) for t in truth])
    need = dict(zip((t.station for t in truth), r.need_db(true)))
    kept = [(u, t) for u, t, refit in zip(r.units, r.true_db, r.refitted) if not refit]
    assert kept and all(need[u] == pytest.approx(t, abs=1e-6) for u, t in kept)
    assert np.all(np.abs(r.score_db - r.true_db) < 4.0)
    assert r.sigma_m(np.array([20.0]))[0] == pytest.approx(10 * r.paper_sigma_m)
