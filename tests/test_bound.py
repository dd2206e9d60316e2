import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from conftest import simulate_fogm
from tropobound.errors import BoundViolation
from tropobound.noise.bound import check_bound, fit_fogm, frontier, margins_db, min_sigma
from tropobound.noise.models import FOGM
from tropobound.spectral.psd import frequency_grid, max_lag_samples, segment_psd

DT = 300.0
F = frequency_grid(max_lag_samples(36 * 3600.0, DT), DT, 4)


@settings(max_examples=80, deadline=None)
@given(
    hnp.arrays(np.float64, F.size, elements=st.floats(-1.0, 1e3)),
    st.floats(60.0, 1e6),
)
def test_min_sigma_bounds_and_is_smallest(env, tau):
    env = env * 1e-3
    if not np.any(env > 0):
        env[0] = 1e-3
    s = min_sigma(env, F, DT, tau)
    model = FOGM(s, tau).sampled_psd(F, DT)
    assert np.all(model >= env)
    # a slightly smaller sigma breaks it
    with pytest.raises(BoundViolation):
        check_bound(FOGM(s * (1 - 1e-6), tau).sampled_psd(F, DT), env, F)


def test_fit_recovers_analytic_fogm_exactly():
    truth = FOGM(0.09, 20 * 3600.0)
    env = truth.sampled_psd(F, DT)
    fit = fit_fogm(env, F, DT)
    assert fit.sigma == pytest.approx(truth.sigma, rel=1e-6)
    assert fit.tau == pytest.approx(truth.tau, rel=1e-3)
    assert fit.min_margin_db >= 0 and fit.min_margin_db < 1e-6


def test_fit_recovers_long_simulated_fogm(rng):
    """A single long FOGM record: the bound recovers sigma and tau within sampling error."""
    truth, n = FOGM(0.05, 2 * 3600.0), 2**21  # 20 years at 5 min
    x = simulate_fogm(rng, n, truth.sigma, truth.tau, DT)
    sp = segment_psd(x, DT, 18 * 3600.0, 36 * 3600.0)
    fit = fit_fogm(sp.psd, sp.frequency, DT)
    # each frequency bin has ~2.5 % relative sd here; the max over ~100 independent bins
    # sits ~3 sd above, so sigma (a square root) is high by ~4 %, and never low
    assert 1.0 <= fit.sigma / truth.sigma < 1.08
    assert fit.tau == pytest.approx(truth.tau, rel=0.15)


def test_frontier_every_point_bounds(rng):
    env = FOGM(0.05, 7200.0).sampled_psd(F, DT) * (1 + 0.3 * rng.random(F.size))
    taus = np.geomspace(600, 1e6, 40)
    sig = frontier(env, F, DT, taus)
    for t, s in zip(taus, sig):
        check_bound(FOGM(s, t).sampled_psd(F, DT), env, F)
    fit = fit_fogm(env, F, DT, tau_grid=taus)
    assert fit.sigma <= sig.min() * (1 + 1e-12)


def test_criteria_and_fixed_tau(rng):
    env = FOGM(0.05, 7200.0).sampled_psd(F, DT) + 1e-4
    a = fit_fogm(env, F, DT, criterion="min_log_excess")
    b = fit_fogm(env, F, DT, criterion="fixed", tau=3600.0)
    assert b.tau == 3600.0
    assert b.sigma == pytest.approx(min_sigma(env, F, DT, 3600.0))
    for fit in (a, b):
        check_bound(fit.model.sampled_psd(F, DT), env, F)
    with pytest.raises(ValueError):
        fit_fogm(env, F, DT, criterion="fixed")
    with pytest.raises(ValueError):
        fit_fogm(env, F, DT, criterion="best")


def test_check_bound_fails_loudly():
    env = FOGM(0.05, 7200.0).sampled_psd(F, DT)
    with pytest.raises(BoundViolation, match="below the envelope"):
        check_bound(FOGM(0.05, 3600.0).sampled_psd(F, DT), env, F)
    m, at = check_bound(2 * env, env, F)
    assert m == pytest.approx(10 * np.log10(2)) and F[0] <= at <= F[-1]
    assert np.isinf(margins_db(env, -env)).all()
