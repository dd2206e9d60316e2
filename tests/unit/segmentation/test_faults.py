"""Storm faults (Appendix A) by both detectors (change-point search, box GLR).

The statistic, detection and localisation, false alarms, ramps, the real-time delay.
"""

import numpy as np
import pytest

from tropobound.segmentation.classify import ClassifyParams, block_means, detect_faults
from tropobound.segmentation.faults import robust_lag1, trapezoid, whiten_ar1
from tropobound.synthetic.fleet import DAY, storm_profile, storm_station_series

DT = 300.0
GLR = ClassifyParams(fault_method="glr")
CHANGEPOINT = ClassifyParams()  # the default


def test_trapezoid_and_storm_profile_exact():
    np.testing.assert_array_equal(trapezoid(4, 0), [1, 1, 1, 1])
    np.testing.assert_allclose(trapezoid(5, 2), [1 / 3, 2 / 3, 1, 1, 1, 2 / 3, 1 / 3])
    p = storm_profile(12, 2, 5, 2)
    np.testing.assert_allclose(p, [0, 0, 1 / 3, 2 / 3, 1, 1, 1, 2 / 3, 1 / 3, 0, 0, 0])


def test_robust_lag1_ignores_a_storm(rng):
    phi = 0.9
    u = rng.standard_normal(20000)
    y = np.empty_like(u)
    y[0] = u[0]
    for k in range(1, y.size):
        y[k] = phi * y[k - 1] + u[k]
    assert robust_lag1(y[1:], y[:-1]) == pytest.approx(phi, abs=0.01)
    y[8000:10000] += 10 * np.std(y)  # a shift held by a tenth of the record
    plain = float(np.corrcoef(y[1:], y[:-1])[0, 1])
    assert abs(robust_lag1(y[1:], y[:-1]) - phi) < min(0.05, 0.5 * abs(plain - phi))
    e, ph = whiten_ar1(y)
    assert e[0] == 0 and ph == pytest.approx(robust_lag1(y[1:], y[:-1]), abs=1e-12)


def _storm(seed, sigma, tau_h, A=0.10, D=7 * DAY, R=6 * 3600.0, days=90):
    rng = np.random.default_rng(seed)
    n = int(days * DAY / DT)
    start = int(0.4 * n)
    x = storm_station_series(rng, n, DT, sigma, tau_h * 3600, step_m=A, start=start, duration_s=D, ramp_s=R)
    return x, start, start + int(round((D + R) / DT))


@pytest.mark.parametrize(
    "params,sigma,tau_h", [(GLR, 0.025, 8.0), (GLR, 0.03, 8.0), (CHANGEPOINT, 0.025, 8.0)], ids=["glr", "glr", "cp"]
)
def test_the_papers_event_is_found_and_placed_at_noisy_stations(params, sigma, tau_h):
    """10 cm for 7 days with 6 h ramps: found in at least 9 of 10 series; start and end within 12 h (median)
    and 4 days (each); the step within 50 %; mostly a real-time alarm before the storm ends."""
    hits, errs, delays = 0, [], []
    for seed in range(10):
        x, a, b = _storm(seed, sigma, tau_h)
        found = [f for f in detect_faults(x, DT, params) if f.start < b and f.stop > a]
        if found:
            f = max(found, key=lambda f: abs(f.z))
            errs.append((abs(f.start - a) * DT, abs(f.stop - b) * DT))
            assert f.step_m == pytest.approx(0.10, rel=0.5)
            delays.append(f.delay_s)
            hits += 1
    assert hits >= 9
    errs = np.array(errs) / 3600
    assert np.all(np.median(errs, axis=0) <= 12) and np.all(errs <= 4 * 24)
    delays = np.array(delays)  # NaN: the statistic reached the threshold only with the falling edge
    assert np.all((delays[np.isfinite(delays)] > 0) & (delays[np.isfinite(delays)] <= 7.25 * DAY))
    assert np.isfinite(delays).mean() >= 0.5


@pytest.mark.parametrize("ramp_h", [0.0, 6.0, 12.0])
def test_ramps(ramp_h):
    """A sharp step and slow onsets are all found at a quiet station, with the fitted ramp near the true one."""
    x, a, b = _storm(7, 0.02, 6.0, R=ramp_h * 3600)
    (f,) = [f for f in detect_faults(x, DT, GLR) if f.start < b and f.stop > a]
    assert abs(f.ramp_s - ramp_h * 3600) <= 6 * 3600
    assert f.step_m == pytest.approx(0.10, rel=0.25)


@pytest.mark.parametrize("params", [GLR, CHANGEPOINT], ids=["glr", "cp"])
def test_a_sharp_step_alarms_within_hours(params):
    x, a, b = _storm(3, 0.01, 8.0, A=0.20, R=0.0)
    (f,) = [f for f in detect_faults(x, DT, params) if f.start < b and f.stop > a]
    assert 0 < f.delay_s <= 2 * 3600 + (f.start - a) * DT


@pytest.mark.parametrize("params", [GLR, CHANGEPOINT], ids=["glr", "cp"])
def test_no_fault_on_storm_free_years_at_the_claimed_rate(params):
    """20 storm-free station-years over the benchmark's sigma and tau: at 1 per 100 station-years, at most one."""
    n = int(365 * DAY / DT)
    false = 0
    for k, (sigma, tau_h) in enumerate(
        [(s, t) for s in (0.01, 0.03, 0.05, 0.06) for t in (2, 8, 24, 30)] + [(0.05, 24)] * 4
    ):
        x = storm_station_series(np.random.default_rng(100 + k), n, DT, sigma, tau_h * 3600)
        false += len(detect_faults(x, DT, params))
    assert false <= 1


def test_a_short_record_is_not_hidden_by_its_own_storm():
    """90 days at a quiet station: the storm holds 8 % of the record. A plain lag-1 estimate of the 6 h means
    is pulled to 0.94 by it, the long-run variance to (11 cm)**2, and the change-point search found nothing."""
    x, a, b = _storm(3, 0.01, 8.0, R=0.0)
    (f,) = [f for f in detect_faults(x, DT, CHANGEPOINT) if f.start < b and f.stop > a]
    assert abs(f.start - a) * DT <= 6 * 3600 and abs(f.stop - b) * DT <= 6 * 3600
    assert f.step_m == pytest.approx(0.10, rel=0.1)


def test_statistic_is_standard_normal_without_a_fault():
    """The self-calibrated statistic of one template over a storm-free record: mean 0, sd 1."""
    from tropobound.segmentation.faults import FaultScan, local_scale, scan_boxes

    x = storm_station_series(np.random.default_rng(11), int(365 * DAY / DT), DT, 0.04, 12 * 3600)
    y, _ = block_means(x, 12)
    e, phi = whiten_ar1(y)
    z, _, _, _ = scan_boxes(FaultScan(e, phi, local_scale(e, 720)), np.array([24]), np.array([3]))
    v = z[0, 0][np.isfinite(z[0, 0])]
    assert abs(np.mean(v)) < 0.1 and np.std(v) == pytest.approx(1.0, abs=0.1)
