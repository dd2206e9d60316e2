"""Segmentation, classification and fault detection (paper Section 3, 5.1.1, Appendix A)."""

import numpy as np
import pytest

from conftest import simulate_fogm
from tropobound.segmentation.classify import (
    ClassifyParams,
    classify_segment,
    detect_faults,
    log_fogm_white,
    log_power_white,
    spectral_shape,
)
from tropobound.segmentation.segment import SegmentParams, segment_station

DT = 300.0
DAY = 86400.0
T2 = 36 * 3600.0
PER_DAY = int(DAY / DT)
TOL_DAYS = 2.0  # stated tolerance on change-point location (6 h blocks, PELT)


def fogm_days(rng, days, sigma, tau, white=0.003):
    n = int(days * PER_DAY)
    return simulate_fogm(rng, n, sigma, tau, DT) + white * rng.standard_normal(n)


def with_gaps(rng, x, p=0.02):
    x = x.copy()
    x[rng.random(x.size) < p] = np.nan
    return x


@pytest.mark.parametrize("factor", [1.5, 2.0, 3.0])
def test_variance_change_points_found(rng, factor):
    sigma, tau = 0.03, 6 * 3600.0
    n = 150 * PER_DAY
    drive = np.ones(n)
    drive[50 * PER_DAY : 100 * PER_DAY] = np.sqrt(factor)
    phi = np.exp(-DT / tau)
    e = rng.standard_normal(n) * sigma * np.sqrt(1 - phi**2) * drive
    import scipy.signal as ss

    x = ss.lfilter([1], [1, -phi], e) + 0.003 * rng.standard_normal(n)
    segs = segment_station(with_gaps(rng, x), DT, T2)
    inner = [s.start / PER_DAY for s in segs[1:]]
    assert len(segs) == 3, [(s.start / PER_DAY, s.category) for s in segs]
    assert abs(inner[0] - 50) <= TOL_DAYS and abs(inner[1] - 100) <= TOL_DAYS
    assert all(s.category in ("wss", "slow") for s in segs)
    assert all(s.stats["meets_min_length"] for s in segs)


@pytest.mark.parametrize("seed", range(4))
def test_stationary_fogm_is_one_wss_segment(seed):
    rng = np.random.default_rng(seed)
    tau = [3, 8, 16, 24][seed] * 3600.0
    x = with_gaps(rng, fogm_days(rng, 365, 0.04, tau))
    x[100 * PER_DAY : 105 * PER_DAY] = np.nan  # an outage is not a change point
    segs = segment_station(x, DT, T2)
    assert [s.category for s in segs] == ["wss"], [(s.start / PER_DAY, s.category, s.reason) for s in segs]


def test_mean_step_is_a_fault(rng):
    x = fogm_days(rng, 120, 0.03, 6 * 3600.0)
    a, b = 60 * PER_DAY, 66 * PER_DAY
    x[a:b] += 0.10
    x = with_gaps(rng, x)
    segs = segment_station(x, DT, T2)
    faults = [s for s in segs if s.category == "fault"]
    assert len(faults) == 1
    f = faults[0]
    assert abs(f.start - a) <= PER_DAY / 2 and abs(f.stop - b) <= PER_DAY / 2
    assert f.stats["step_m"] == pytest.approx(0.10, abs=0.02)
    assert not f.in_envelope
    # the rest of the station still contributes
    rest = [s for s in segs if s.category != "fault"]
    assert rest and sum(s.stop - s.start for s in rest) >= 110 * PER_DAY


def test_no_fault_without_step(rng):
    for tau in (3 * 3600.0, 20 * 3600.0):
        assert detect_faults(with_gaps(rng, fogm_days(rng, 365, 0.06, tau)), DT) == []


def flicker(rng, n, sigma_f=0.01):
    f = np.fft.rfftfreq(2 * n, DT)
    spec = np.zeros(f.size, complex)
    spec[1:] = (rng.standard_normal(f.size - 1) + 1j * rng.standard_normal(f.size - 1)) / np.sqrt(f[1:])
    return sigma_f * np.fft.irfft(spec)[:n] * np.sqrt(f.size)


@pytest.mark.parametrize("days", [60, 200, 365])
def test_flicker_is_unstable(rng, days):
    x = with_gaps(rng, flicker(rng, days * PER_DAY))
    segs = segment_station(x, DT, T2)
    assert {s.category for s in segs} == {"unstable"}, [(s.category, s.reason) for s in segs]
    assert all(s.stats["plaw_cost_ratio"] < 0.3 and 0.7 < s.stats["plaw_alpha"] < 1.3 for s in segs)


@pytest.mark.parametrize("model", [log_fogm_white, log_power_white])
def test_shape_models_values_and_jacobians(model):
    """The two PSD shapes of spectral_shape: exact values, and the analytic Jacobians against finite differences."""
    from scipy.optimize import approx_fprime

    f = np.geomspace(1e-7, 1.6e-3, 40)
    theta = np.array([np.log(4e-4), 1.3, np.log(2e-6)]) if model is log_power_white else np.log([4e-4, 5e4, 2e-6])
    value, jac = model(theta, f)
    if model is log_fogm_white:
        expected = np.log(2 * 4e-4 * 5e4 / (1 + (2 * np.pi * f * 5e4) ** 2) + 2e-6)
    else:
        expected = np.log(4e-4 * f**-1.3 + 2e-6)
    np.testing.assert_allclose(value, expected, rtol=1e-13)
    num = np.array([approx_fprime(theta, lambda th, i=i: model(th, f)[0][i], 1e-7) for i in range(f.size)])
    np.testing.assert_allclose(jac, num, rtol=1e-5, atol=1e-6)


def test_spectral_shape_tells_fogm_from_flicker(rng):
    """A FOGM has a plateau (cost ratio above 1); flicker noise fits the power law with alpha near 1."""
    n = 365 * PER_DAY
    assert spectral_shape(simulate_fogm(rng, n, 0.05, 6 * 3600.0, DT), DT)[1] > 1
    alpha, ratio = spectral_shape(flicker(rng, n), DT)
    assert ratio < 0.3
    assert alpha == pytest.approx(1.0, abs=0.2)


def test_eq3_test_separates_slow_from_rapid(rng):
    tau = 6 * 3600.0
    t = np.arange(240) * 6 * 3600.0
    noise = 0.15 * rng.standard_normal(t.size)
    # variance doubling over 60 days: significant but slow (tau d ln R/dt ~ 0.003)
    cat, reason, st = classify_segment(DT, tau, np.log(2) * t / t[-1] + noise, t)
    assert cat == "slow" and st["eq3_ratio"] < 0.1 and st["trend_t"] > 3, reason
    # no trend: wss
    cat, _, st = classify_segment(DT, tau, noise, t)
    assert cat == "wss" and st["trend_t"] < 3
    # variance changing e-fold within ~5 correlation times: Eq. 3 fails -> fault
    cat, reason, st = classify_segment(DT, tau, t / (5 * tau) + noise, t)
    assert classify_segment(DT, tau, noise, t, station_shape=(1.0, 0.05))[0] == "unstable"
    assert cat == "fault" and st["eq3_ratio"] >= 0.1, reason


def test_method_none_and_params():
    x = np.arange(1000.0)
    x[:5] = np.nan
    segs = segment_station(x, DT, T2, SegmentParams(method="none"))
    assert len(segs) == 1 and segs[0].start == 5 and segs[0].category == "unclassified"
    with pytest.raises(ValueError, match="changepoint"):
        segment_station(x, DT, T2, SegmentParams(method="magic"))
    assert ClassifyParams(fault_min_step_m=0.2).fault_min_step_m == 0.2


# the change-point search by windows: linear in the record's length, the same change points


def test_changepoints_in_one_window_are_ruptures_own():
    import ruptures as rpt

    from tropobound.segmentation.changepoints import changepoints

    z = np.random.default_rng(5).standard_normal(600)
    z[200:350] += 3.0
    want = rpt.KernelCPD(kernel="linear", min_size=5).fit(z).predict(pen=20.0)
    assert changepoints(z, 5, 20.0, window=600) == want
    assert [abs(a - b) <= 2 for a, b in zip(want, [200, 350, 600])] == [True] * 3


@pytest.mark.parametrize("edge_offset", [0, 1, -1, 37])
def test_changepoints_by_windows_find_every_change(edge_offset):
    """Mean steps anywhere, also on a window's edge and in the overlaps, are found by the windowed search."""
    from tropobound.segmentation.changepoints import changepoints

    rng = np.random.default_rng(6)
    n, window = 5000, 1000
    overlap = window // 4
    # window k starts at k * (window - overlap) and hands over to window k + 1 half an overlap later:
    # steps at and near both kinds of edge, and between them
    start = window - overlap
    steps = sorted(
        {
            start + edge_offset,
            start + overlap // 2 + 400 + edge_offset,
            2 * start + overlap // 2 + edge_offset,
            3000,
            4200,
        }
    )
    level = np.zeros(n)
    for k, s in enumerate(steps):
        level[s:] += 4.0 if k % 2 == 0 else -4.0
    z = level + rng.standard_normal(n)
    got = changepoints(z, 10, 40.0, window)
    assert got[-1] == n and got == sorted(got)
    assert len(got) - 1 == len(steps)
    assert all(abs(g - s) <= 2 for g, s in zip(got[:-1], steps))
    # and the result is the one-window search's
    assert got == changepoints(z, 10, 40.0, window=n)
