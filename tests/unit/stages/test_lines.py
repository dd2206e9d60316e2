"""Narrow spectral lines as their own term (noise.models.SpectralLine, stages.imu.fit_with_lines): the PSD against
its analytic truth, the bound with lines, and a Kalman filter designed with one, by Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import quad

from tropobound.config_types import section
from tropobound.noise.models import (
    FOGM,
    SpectralLine,
    SumModel,
    WhiteNoise,
    model_components,
    model_from_components,
    scaled,
)
from tropobound.stages.imu import find_lines, fit_with_lines, lifted_fit

DT = 0.01
LINE = SpectralLine(0.3, 2.0, 0.05)


def test_the_line_psd_integrates_to_its_variance_and_peaks_at_f0():
    v = 2 * (quad(LINE.psd, 0, 4, points=[2], limit=500)[0] + quad(LINE.psd, 4, np.inf, limit=500)[0])
    assert v == pytest.approx(LINE.sigma**2, rel=1e-9)
    f = np.linspace(0.5, 4, 35001)
    assert f[np.argmax(LINE.psd(f))] == pytest.approx(LINE.f0 * np.sqrt(1 - 2 * LINE.zeta**2), abs=1e-4)


def test_the_sampled_psd_is_the_aliased_sum_and_the_state_space_is_stationary():
    f = np.array([0.0, 0.1, 2.0, 10.0, 49.0])
    alias = sum(LINE.psd(f + n / DT) for n in range(-20000, 20001))
    np.testing.assert_allclose(LINE.sampled_psd(f, DT), alias, rtol=1e-6)
    grid = np.linspace(-0.5 / DT, 0.5 / DT, 400001)
    assert np.trapezoid(LINE.sampled_psd(grid, DT), grid) == pytest.approx(LINE.sigma**2, rel=1e-9)
    d = LINE.state_space(DT)
    np.testing.assert_allclose(d.F @ d.P0 @ d.F.T + d.Q, d.P0, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(d.F, sla.expm(np.array([[0, 1], [-((2 * np.pi * 2.0) ** 2), -0.4 * np.pi]]) * DT))


def test_a_line_records_scales_and_refuses_nonsense():
    m = SumModel((WhiteNoise(1e-4), FOGM(0.01, 10.0), LINE))
    assert model_from_components(model_components(m)) == m
    f = np.linspace(0, 50, 101)
    np.testing.assert_allclose(scaled(m, 3.0).sampled_psd(f, DT), 10**0.3 * m.sampled_psd(f, DT), rtol=1e-12)
    for bad in ((0.1, 0.0, 0.1), (0.1, 1.0, 1.0), (-1.0, 1.0, 0.1)):
        with pytest.raises(ValueError, match="spectral line"):
            SpectralLine(*bad)


def envelope_with_line(line_gain: float = 8.0) -> tuple[np.ndarray, np.ndarray]:
    """White noise on 48 log bins with one bin at 17.9 Hz raised ``line_gain`` times (an ADIS16405 gyro's)."""
    f = np.geomspace(4e-4, 45.0, 48)
    env = np.full(f.size, 3e-7) + FOGM(2e-4, 100.0).sampled_psd(f, DT)
    k = int(np.argmin(np.abs(f - 17.9)))
    env[k] *= line_gain
    return f, env


def test_a_narrow_line_gets_its_own_term_and_the_white_level_comes_down():
    f, env = envelope_with_line()
    taus = np.geomspace(0.1, 1e5, 30)
    ((f0, zetas),) = find_lines(env, f)
    k = int(np.argmin(np.abs(f - 17.9)))
    width = 0.5 * (f[k + 1] - f[k - 1])  # the bin's width, Hz
    assert f0 == pytest.approx(f[k])
    assert zetas == pytest.approx((width / (np.pi * f0), width / (2 * f0)), rel=1e-12)  # power-matched, bin-wide
    fit = fit_with_lines(env, f, DT, taus, max_lines=3)
    base = fit.without_lines
    assert len(fit.lines) == 1 and base is not None and not base.lines
    assert fit.level <= 1.05 * 3e-7 < base.level / 4  # the line no longer lifts the white level
    assert fit.stationary_variance(DT) < base.stationary_variance(DT)
    for m in (fit, base):  # both bound the envelope at every frequency
        assert np.all(m.model.sampled_psd(f, DT) >= env)
    paper = fit_with_lines(env, f, DT, taus, max_lines=0)  # max_lines 0: Eq. 26 as before
    assert not paper.lines and paper.level == base.level and paper.without_lines is None


def test_a_power_matched_line_carries_the_power_the_bin_measured():
    """The line's variance is the bin's excess power, 2 x excess PSD x bin width (two-sided), not pi / 2 times it:
    a Lorentzian's area is pi / 2 times its peak x half-power width, and its half-power width is 2 / pi of the bin's."""
    f, env = envelope_with_line()
    fit = fit_with_lines(env, f, DT, np.geomspace(0.1, 1e5, 30), max_lines=3)
    ((line,),) = (fit.lines,)
    k = int(np.argmin(np.abs(f - 17.9)))
    width = 0.5 * (f[k + 1] - f[k - 1])
    assert line.zeta == pytest.approx(width / (np.pi * line.f0), rel=1e-12)  # the power-matched width predicts less
    others = fit.model.sampled_psd(f[k : k + 1], DT)[0] - line.sampled_psd(f[k : k + 1], DT)[0]
    excess_power = 2.0 * (env[k] - others) * width
    assert line.sigma**2 == pytest.approx(excess_power, rel=0.01)
    assert np.all(fit.model.sampled_psd(f, DT) >= env * (1 - 1e-9))


def test_the_shaped_lift_refits_a_bound_above_the_lifted_psd_and_a_flat_one_raises_every_term():
    """stages.imu.lifted_fit: with a shape w, the offered bound's PSD lies on or above the fitted PSD lifted by
    q w(f) + margin at every frequency (so above the envelope), and above it by less than the uniform lift where
    w < 1; without a shape every term is raised by exactly q + margin dB."""
    from functools import partial

    from tropobound.stages.coverage import Calibration

    f, env = envelope_with_line()
    taus = np.geomspace(0.1, 1e5, 30)
    fit = fit_with_lines(env, f, DT, taus, max_lines=3)
    refit = partial(fit_with_lines, f=f, dt=DT, tau_grid=taus, max_lines=3)
    w = np.where(f < 1e-2, 1.0, 0.2)  # the lift where the units differ: below 10 mHz
    shaped = Calibration([], 0.8, 5, 4.0, 4.0, 0.8, 0.8, shape=w)
    out = lifted_fit(fit, shaped, 0.5, env, f, DT, refit)
    target = fit.model.sampled_psd(f, DT) * 10 ** ((4.0 * w + 0.5) / 10)
    got = out.model.sampled_psd(f, DT)
    assert np.all(got >= target * (1 - 1e-9)) and np.all(got >= env) and out.min_margin_db >= 0.5 - 1e-9
    uniform = lifted_fit(fit, Calibration([], 0.8, 5, 4.0, 4.0, 0.8, 0.8), 0.5, env, f, DT, refit)
    np.testing.assert_allclose(uniform.model.sampled_psd(f, DT), fit.model.sampled_psd(f, DT) * 10**0.45, rtol=1e-9)
    assert out.level < uniform.level  # the white band, where w = 0.2, is not raised by the full 4.5 dB


def test_no_line_no_term():
    f, env = envelope_with_line(line_gain=1.0)
    assert find_lines(env, f) == []
    assert not fit_with_lines(env, f, DT, np.geomspace(0.1, 1e5, 20), max_lines=3).lines


def _filter_error_variance(design: SumModel, truth: SumModel, n_steps: int, n_runs: int, seed: int) -> tuple:
    """A static sensor: the filter estimates a constant x from z = x + u, with the error u modelled by
    ``design``; u drawn from ``truth``. Returns the filter's predicted and the Monte Carlo variance of x's error."""
    d = design.state_space(DT)
    F = sla.block_diag([[1.0]], d.F)
    Q = sla.block_diag([[0.0]], d.Q)
    H = np.hstack([[[1.0]], d.H])
    P = sla.block_diag([[1.0]], d.P0)
    K = []
    for _ in range(n_steps):  # the Riccati recursion: the filter's gains and its predicted covariance
        S = H @ P @ H.T + d.R
        G = P @ H.T / S
        K.append(G)
        P = (np.eye(F.shape[0]) - G @ H) @ P
        P = F @ P @ F.T + Q
    predicted = P[0, 0]
    rng = np.random.default_rng(seed)
    t = truth.state_space(DT)
    L0, Lq = np.linalg.cholesky(t.P0), np.linalg.cholesky(t.Q)
    s = rng.standard_normal((n_runs, t.n)) @ L0.T
    x = rng.standard_normal(n_runs)
    xh = np.zeros((n_runs, F.shape[0]))
    for G in K:
        z = x + s @ t.H[0] + np.sqrt(t.R) * rng.standard_normal(n_runs)
        xh = xh + (z - xh @ H[0])[:, None] * G[:, 0]
        xh = xh @ F.T
        s = s @ t.F.T + rng.standard_normal((n_runs, t.n)) @ Lq.T
    return predicted, float(np.mean((xh[:, 0] - x) ** 2))


@pytest.mark.parametrize(("truth_sigma", "bounded"), [(0.7 * LINE.sigma, True), (2.0 * LINE.sigma, False)])
def test_a_filter_designed_with_a_line_predicts_at_least_the_actual_variance(truth_sigma, bounded):
    """Eq. 4-5 for the new term: a truth whose PSD lies under the design's gives at most the predicted variance;
    one whose line is twice the design's does not (Monte Carlo, 4000 runs)."""
    design = SumModel((WhiteNoise(1e-4), FOGM(0.05, 1.0), LINE))
    truth = SumModel((WhiteNoise(0.8e-4), FOGM(0.03, 1.0), SpectralLine(truth_sigma, LINE.f0, LINE.zeta)))
    f = np.linspace(0, 0.5 / DT, 20001)
    assert np.all(truth.sampled_psd(f, DT) <= design.sampled_psd(f, DT)) == bounded
    predicted, actual = _filter_error_variance(design, truth, 300, 4000, seed=1)
    se = actual * np.sqrt(2 / 4000)
    assert (actual <= predicted + 2 * se) if bounded else (actual > predicted + 2 * se), (actual, predicted)


def _binned_truth(f0: float, params, n: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """A line unit's true PSD as the IMU spectra see it."""
    from tropobound.synthetic.imu import binned_truth, line_truth

    f, _ = params.estimate(np.zeros(n), dt)
    return binned_truth(line_truth(f0)["accel_x"], f[1:], dt, params.bins_per_decade)


@pytest.mark.slow
@pytest.mark.parametrize("tolerance", [0.0, 0.25])
def test_a_line_tolerance_covers_new_units_whose_line_moves_within_it(tolerance):
    """Four synthetic units show their line within 4 % of 3 Hz; new units have it anywhere in 3 Hz (1 +- 0.22).
    With a 0.25 tolerance every new unit's true PSD lies under the bound; with fixed lines (0) some do not."""
    from tropobound.stages.imu import ImuSpectraParams, bound_channels, spectra
    from tropobound.synthetic.imu import line_truth, synthetic_recording

    rate, hours, f0 = 125.0, 0.25, 3.0
    params = ImuSpectraParams()
    specs = [
        spectra(synthetic_recording(f"r{k}", 70 + k, hours, rate, line_truth(f0 * (1 + u))), params)
        for k, u in enumerate((-0.03, 0.0, 0.02, 0.04))
    ]
    cfg = section("imu.bound", {"line_tolerance": tolerance})
    env, fits, _, coverage = bound_channels(specs, cfg)
    assert coverage["accel_x"]["line_tolerance"] == pytest.approx(max(tolerance, 0.04), abs=0.03) or tolerance == 0
    dt, n = 1.0 / rate, int(hours * 3600 * rate)
    short = []
    for u in np.linspace(-0.22, 0.22, 9):
        fb, truth = _binned_truth(f0 * (1 + u), params, n, dt)
        bound = fits["accel_x"].model.sampled_psd(fb, dt)
        short.append(float(np.max(10 * np.log10(truth / bound))))
    if tolerance:
        assert max(short) <= 0.0, short
        assert coverage["accel_x"]["line_tolerance_price"]["max_psd_db"] > 0  # it costs, and says how much
    else:
        assert max(short) > 1.0, short  # fixed lines: a unit whose line moved a bin is not covered
