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
@given(hnp.arrays(np.float64, F.size, elements=st.floats(-1.0, 1e3)), st.floats(60.0, 1e6))
def test_min_sigma_bounds_and_is_smallest(env, tau):
    # values are kept above 1e-200 m2/Hz (or made 0): near the subnormal range (1e-308) the sampled PSD cannot
    # be evaluated to the ulp, and min_sigma says so (BoundViolation) rather than return a non-bound
    env = np.where(np.abs(env) < 1e-197, 0.0, env) * 1e-3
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


# FOGM + white noise (bound.model: fogm_white): one linear program per tau


def test_fogm_white_recovers_an_analytic_envelope():
    """An envelope that is itself FOGM + white: at the true tau the program returns the truth exactly
    (objective 1), and the scan picks that tau."""
    from tropobound.noise.bound import fit_composite
    from tropobound.noise.models import SumModel, WhiteNoise

    dt, tau = 300.0, 5 * 3600.0
    f = frequency_grid(2048, dt)
    truth = SumModel((WhiteNoise(0.02), FOGM(0.1, tau)))
    env = truth.sampled_psd(f, dt)
    taus = np.geomspace(3600.0, 25 * 3600.0, 25)  # 5 h is the 13th point
    assert np.any(np.isclose(taus, tau, rtol=1e-12))
    fit = fit_composite(env, f, dt, taus, ("white", "fogm"))
    assert fit.tau_g == pytest.approx(tau, rel=1e-12) and fit.objective == pytest.approx(1.0, abs=1e-9)
    assert fit.level == pytest.approx(0.02, rel=1e-6) and fit.sigma_g == pytest.approx(0.1, rel=1e-6)
    assert fit.K == 0.0 and [type(c).__name__ for c in fit.model.components] == ["WhiteNoise", "FOGM"]
    assert np.all(fit.model.sampled_psd(f, dt) >= env) and fit.min_margin_db >= 0


@settings(max_examples=25, deadline=None)
@given(
    hnp.arrays(np.float64, 40, elements=st.floats(0.05, 20.0)),
    st.floats(600.0, 1e5),
)
def test_fogm_white_bounds_any_envelope_and_is_no_looser_than_the_fogm(noise, tau):
    """Every point of the scan bounds the envelope; the chosen pair's mean ratio is no larger than the
    FOGM bound's (a FOGM is the pair with level 0, so the program can always return it)."""
    from tropobound.noise.bound import composite_lp, fit_composite

    dt = 300.0
    f = np.linspace(0, 0.5 / dt, noise.size)
    env = FOGM(0.05, tau).sampled_psd(f, dt) * noise
    taus = np.geomspace(600.0, 1e6, 12)
    fit = fit_composite(env, f, dt, taus, ("white", "fogm"))
    for row in fit.feasible:
        S = row["level"] + FOGM(row["sigma_g"], row["tau_g_s"]).sampled_psd(f, dt)
        assert np.all(S >= env)
    for t in taus:
        s = min_sigma(env, f, dt, t)
        _, obj = composite_lp(env, f, dt, t, ("white", "fogm"))
        assert obj <= np.mean(FOGM(s, t).sampled_psd(f, dt) / env) * (1 + 1e-9)


def _one_program(env, f, dt, tau, components):
    """The composite program with every frequency's constraint at once: the reference of the constraint generation."""
    from scipy.optimize import linprog

    from tropobound.noise.bound import composite_columns

    A = composite_columns(f, dt, tau, components) / env[:, None]
    scale = 1.0 / A.max(axis=0)
    res = linprog((A * scale).mean(axis=0), A_ub=-A * scale, b_ub=-np.ones(f.size), method="highs")
    return res.fun


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), tau=st.floats(600.0, 1e6))
def test_the_composite_program_by_constraint_generation_is_the_program_with_every_frequency(seed, tau):
    """Solved on a few frequencies and the constraints it breaks added, the program's optimum is the optimum with all
    2,000 constraints at once (to 1e-9), whatever the envelope; the tau scan, each tau started from the last one's
    constraints, gives each tau's optimum too, and every point bounds the envelope."""
    from tropobound.noise.bound import COMPOSITE_COMPONENTS, composite_lp, fit_composite
    from tropobound.noise.models import RandomWalk, SumModel, WhiteNoise

    r = np.random.default_rng(seed)
    dt = 300.0
    f = np.linspace(0.5 / dt / 2000, 0.5 / dt, 2000)
    truth = SumModel(
        (WhiteNoise(10 ** r.uniform(-3, 0)), FOGM(10 ** r.uniform(-2, -0.5), tau), RandomWalk(10 ** r.uniform(-6, -4)))
    )
    env = truth.sampled_psd(f, dt) * r.chisquare(4, f.size) / 4
    for comps in (COMPOSITE_COMPONENTS, ("white", "fogm")):
        x, obj = composite_lp(env, f, dt, tau, comps)
        assert obj == pytest.approx(_one_program(env, f, dt, tau, comps), rel=1e-9)
    taus = np.geomspace(600.0, 1e6, 6)
    scan = fit_composite(env, f, dt, taus, COMPOSITE_COMPONENTS)
    for row in scan.feasible:
        assert row["objective"] == pytest.approx(
            _one_program(env, f, dt, row["tau_g_s"], COMPOSITE_COMPONENTS), rel=1e-9
        )
        S = SumModel(
            (WhiteNoise(row["level"]), FOGM(row["sigma_g"], row["tau_g_s"]), RandomWalk(row["K"]))
        ).sampled_psd(f, dt)
        assert np.all(S >= env)
