import numpy as np
import pytest

from conftest import simulate_fogm
from tropobound.noise.models import FOGM
from tropobound.spectral.psd import frequency_grid, max_lag_samples, psd_from_acf, recolour_acf, segment_psd
from tropobound.spectral.window import DEFAULT_T1_S, DEFAULT_T2_S, langel

DT = 300.0
T1, T2 = 6 * 3600.0, 12 * 3600.0


def windowed_truth(m: FOGM, white: float = 0.0, dt: float = DT, pad: int = 4) -> tuple[np.ndarray, np.ndarray]:
    K = max_lag_samples(T2, dt)
    R = m.acf(np.arange(K + 1) * dt)
    R[0] += white**2
    return frequency_grid(K, dt, pad), psd_from_acf(R, dt, T1, T2, pad)


def test_eq13_equals_direct_sum(rng):
    K = max_lag_samples(T2, DT)
    R = rng.standard_normal(K + 1)
    f = frequency_grid(K, DT, 3)
    S = psd_from_acf(R, DT, T1, T2, 3)
    k = np.arange(-K, K + 1)
    w = langel(k * DT, T1, T2) * R[np.abs(k)]
    want = DT * (w[None, :] * np.cos(2 * np.pi * f[:, None] * k[None, :] * DT)).sum(axis=1)
    np.testing.assert_allclose(S, want, rtol=1e-10, atol=1e-12 * np.abs(want).max())


def test_parseval(rng):
    K = max_lag_samples(T2, DT)
    R = FOGM(0.05, 7200.0).acf(np.arange(K + 1) * DT)
    S = psd_from_acf(R, DT, T1, T2, 4)
    full = np.concatenate([S, S[1:-1][::-1]])  # the whole circle of frequencies
    assert full.mean() / DT == pytest.approx(R[0], rel=1e-12)


def test_recolour_inverts_prewhitening():
    phi, K = 0.95, 60
    Rx = FOGM(1.0, -DT / np.log(phi)).acf(np.arange(400) * DT)
    # R_e = (1 + phi^2) R_x(k) - phi (R_x(k-1) + R_x(k+1)): here a delta (AR(1) innovations)
    Re = (1 + phi**2) * Rx[1:-1] - phi * (Rx[:-2] + Rx[2:])
    Re = np.concatenate([[(1 + phi**2) * Rx[0] - 2 * phi * Rx[1]], Re])
    np.testing.assert_allclose(recolour_acf(Re[:300], phi, K), Rx[: K + 1], rtol=1e-9)


@pytest.mark.parametrize("estimator", ["direct", "prewhitened"])
def test_fogm_segment_psd_matches_windowed_truth(rng, estimator):
    m, white, n, reps = FOGM(0.05, 2 * 3600.0), 0.003, 2**16, 16
    f, truth = windowed_truth(m, white)
    ratios = []
    for _ in range(reps):
        x = simulate_fogm(rng, n, m.sigma, m.tau, DT) + white * rng.standard_normal(n)
        sp = segment_psd(x, DT, T1, T2, estimator=estimator)
        np.testing.assert_array_equal(sp.frequency, f)
        ratios.append(sp.psd / truth)
    mean = np.mean(ratios, axis=0)
    # the mean of 16 estimates: each has ~12 % relative sd here, so the mean ~3 %; 5 sd
    np.testing.assert_allclose(mean, 1.0, atol=0.15)
    assert abs(np.median(mean) - 1) < 0.02


def test_prewhitening_removes_gap_noise_floor(rng):
    """The trap of random missing epochs, and the estimator that avoids it."""
    m, white, n = FOGM(0.05, 6 * 3600.0), 0.002, 105120
    t1, t2 = DEFAULT_T1_S, DEFAULT_T2_S  # the default 18 h / 36 h window: 432 lags
    K = max_lag_samples(t2, DT)
    R = m.acf(np.arange(K + 1) * DT)
    R[0] += white**2
    f, truth = frequency_grid(K, DT, 4), psd_from_acf(R, DT, t1, t2, 4)
    hi = f > 0.5 * f[-1]
    worst = {"direct": [], "prewhitened": []}
    for _ in range(6):
        x = simulate_fogm(rng, n, m.sigma, m.tau, DT) + white * rng.standard_normal(n)
        x[rng.random(n) < 0.03] = np.nan
        for est in worst:
            r = segment_psd(x, DT, t1, t2, estimator=est).psd[hi] / truth[hi]
            worst[est].append(np.max(np.abs(r - 1)))
    # the direct estimator's high-frequency scatter is several times the truth...
    assert np.median(worst["direct"]) > 0.9
    # ...the prewhitened one stays within the no-gap scatter (~8 % sd per bin, 216 bins)
    assert max(worst["prewhitened"]) < 0.45
    assert np.median(worst["direct"]) > 3 * np.median(worst["prewhitened"])


def test_prewhitened_equals_direct_for_white_noise(rng):
    x = rng.standard_normal(20000)
    a = segment_psd(x, DT, T1, T2, estimator="direct")
    b = segment_psd(x, DT, T1, T2, estimator="prewhitened")
    assert abs(b.prewhiten_phi) < 0.05
    np.testing.assert_allclose(b.psd, a.psd, rtol=0.15)


def test_errors():
    with pytest.raises(ValueError, match="estimator"):
        segment_psd(np.ones(1000), DT, T1, T2, estimator="nope")
    x = np.full(1000, np.nan)
    x[::200] = 1.0
    with pytest.raises(ValueError, match="no valid"):
        segment_psd(x, DT, T1, T2, estimator="direct")


@pytest.mark.parametrize("kp", [144, 8000])  # the direct convolution, and the transforms beyond it
def test_recolouring_convolves_as_scipy_signal_does(kp):
    """recolour_acf's convolution (numpy's direct one for short ACFs, scipy.fft's product of transforms for long
    ones, so that a PSD job does not import scipy.signal) equals scipy.signal.fftconvolve's."""
    from scipy import signal

    from tropobound.spectral.psd import recolour_acf

    re_ = np.random.default_rng(kp).standard_normal(kp + 1)
    phi, k = 0.93, 144
    full = np.concatenate([re_[:0:-1], re_])
    h = phi ** np.abs(np.arange(-(kp + k), kp + k + 1)) / (1 - phi**2)
    want = signal.fftconvolve(full, h, mode="full")[2 * kp + k : 3 * kp + 2 * k + 1 - kp]
    np.testing.assert_allclose(recolour_acf(re_, phi, k), want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize(("na", "nb"), [(50, 70), (3000, 2000)])  # the direct sum, and the transforms
def test_convolve_is_scipy_signal_fftconvolve_and_broadcasts_along_an_axis(na, nb):
    """tropobound.spectral.acf.convolve, 1-D and as the Kalman check drives a filter: a (L, 1) input against an
    (L, n) impulse response along axis 0, equals scipy.signal.fftconvolve(..., axes=0) to rounding."""
    from scipy import signal

    from tropobound.spectral.acf import convolve

    rng = np.random.default_rng(na)
    a, b = rng.standard_normal(na), rng.standard_normal(nb)
    want = signal.fftconvolve(a, b)
    np.testing.assert_allclose(convolve(a, b), want, rtol=1e-10, atol=1e-12 * np.abs(want).max())
    u, h = rng.standard_normal((na, 1)), rng.standard_normal((na, 3))
    want2 = signal.fftconvolve(u, h, axes=0)
    got2 = convolve(u, h)
    assert got2.shape == want2.shape == (2 * na - 1, 3)
    np.testing.assert_allclose(got2, want2, rtol=1e-10, atol=1e-12 * np.abs(want2).max())
