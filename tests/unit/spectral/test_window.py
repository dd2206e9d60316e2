import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tropobound.spectral.window import langel

T1, T2 = 7 * 3600.0, 14 * 3600.0  # the paper's Figure 2


@np.errstate(over="ignore")
def eq11_literal(tau, T1, T2):
    """Eq. 11-12 transcribed branch by branch, both signs of lag."""
    out = []
    for t in np.atleast_1d(tau):
        if t < -T2 or t > T2:
            out.append(0.0)
        elif -T1 <= t <= T1:
            out.append(1.0)
        elif t < -T1:
            eta = 1 - 2 * (T1 + t) / (T1 - T2)
            out.append(-1 / (np.exp(4 * eta / (1 - eta**2)) + 1) + 1 if abs(eta) < 1 else (0.0 if eta <= -1 else 1.0))
        else:
            eta = 1 + 2 * (T2 - t) / (T1 - T2)
            out.append(1 / (np.exp(4 * eta / (1 - eta**2)) + 1) if abs(eta) < 1 else (1.0 if eta <= -1 else 0.0))
    return np.array(out)


def test_corners_and_midpoint():
    tau = np.array([-2 * T2, -T2, -T1, 0.0, T1, T2, 2 * T2])
    np.testing.assert_array_equal(langel(tau, T1, T2), [0, 0, 1, 1, 1, 0, 0])
    # eta = 0 half way through the taper: 1/(e^0 + 1) = 1/2
    mid = 0.5 * (T1 + T2)
    np.testing.assert_allclose(langel([mid, -mid], T1, T2), [0.5, 0.5], rtol=1e-15)
    # continuity at both corners
    eps = 1e-6 * T1
    assert langel(T1 + eps, T1, T2) == pytest.approx(1.0, abs=1e-12)
    assert langel(T2 - eps, T1, T2) == pytest.approx(0.0, abs=1e-12)


def test_matches_eq11_both_branches():
    tau = np.linspace(-1.2 * T2, 1.2 * T2, 2001)
    np.testing.assert_allclose(langel(tau, T1, T2), eq11_literal(tau, T1, T2), rtol=1e-12, atol=1e-15)


@given(st.floats(1.0, 1e5), st.floats(1.01, 10.0), st.floats(-3.0, 3.0))
def test_even_bounded_monotone(t1, ratio, frac):
    t2 = t1 * ratio
    tau = frac * t2
    w = langel(np.array([tau, -tau]), t1, t2)
    assert w[0] == w[1]
    assert 0.0 <= w[0] <= 1.0
    grid = np.linspace(0, 1.5 * t2, 500)
    assert np.all(np.diff(langel(grid, t1, t2)) <= 0)


def test_rejects_bad_parameters():
    with pytest.raises(ValueError):
        langel(0.0, 10.0, 5.0)
    with pytest.raises(ValueError):
        langel(0.0, 0.0, 5.0)
