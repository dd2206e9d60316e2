"""Sampling distribution of PSD estimates: equivalent degrees of freedom, upper and lower confidence limits.

A PSD estimate ``S_hat`` of a Gaussian process is approximately distributed as
``S chi2_nu / nu`` about the quantity it estimates (Percival & Walden 1993,
Section 6.10): for Eq. 13 that quantity is the true PSD smoothed by the
window's spectral window, not the PSD itself. The one-sided upper limit at
confidence ``p`` is then ``nu S_hat / chi2_nu^{-1}(1 - p)``: the estimated
quantity lies below it with probability ``p``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from tropobound.spectral.window import langel

__all__ = [
    "lag_window_dof",
    "lag_window_bandwidth",
    "upper_limit",
    "lower_limit",
    "segment_upper_limits",
    "segment_dof",
    "estimate_noise_normals",
]


def lag_window_dof(n_pairs: npt.ArrayLike, dt: float, T1: float, T2: float) -> np.ndarray:
    """Equivalent degrees of freedom of the Eq. 13 estimate of a segment with gaps.

    ``nu = 2 / sum_{k=-K}^{K} Lambda(k dt)**2 / n_k``

    with ``Lambda`` the Langel window and ``n_k`` the valid pairs at lag
    ``k``: each lag's ACF estimate averages ``n_k`` products, so its variance
    goes as ``1 / n_k``. Without gaps (``n_k`` about ``N``) this is the
    classical ``2 N / sum_k Lambda_k**2`` of a lag-window estimator (Percival
    & Walden 1993, Eq. 255a). It holds away from 0 Hz and Nyquist; within half
    a bandwidth (:func:`lag_window_bandwidth`) of either the estimate is real
    by symmetry and has half as many.

    Where it holds (``tests/unit/spectral/test_confidence.py``, Monte Carlo): for the
    prewhitened estimator, with the valid pairs of the prewhitened series,
    gaps or not; for the direct one only without gaps (random gaps add a
    white floor of estimation noise that dominates where the PSD is low, the
    reason the workflow prewhitens). It assumes the PSD smooth over the
    window's bandwidth: when the correlation time nears the lag range ``T2``
    the lowest frequencies scatter several times more than ``nu`` says.

    Parameters
    ----------
    n_pairs : array_like
        Valid pairs per lag, lags ``0..K`` along the last axis.
    dt : float
        Sample interval, s.
    T1, T2 : float
        Window parameters, s.

    Returns
    -------
    numpy.ndarray
        ``nu``, shape ``n_pairs.shape[:-1]``.
    """
    n = np.asarray(n_pairs, dtype=float)
    K = n.shape[-1] - 1
    w2 = langel(np.arange(K + 1) * dt, T1, T2) ** 2
    with np.errstate(divide="ignore"):
        terms = np.where(w2 > 0, w2 / n, 0.0)
    return 2.0 / (terms[..., 0] + 2.0 * terms[..., 1:].sum(axis=-1))


def lag_window_bandwidth(K: int, dt: float, T1: float, T2: float) -> float:
    """Bandwidth (Hz) of the Langel lag window: ``1 / (dt sum_{k=-K}^{K} Lambda(k dt)**2)`` (P & W Eq. 251e)."""
    w2 = langel(np.arange(K + 1) * dt, T1, T2) ** 2
    return 1.0 / (dt * (w2[0] + 2.0 * w2[1:].sum()))


def upper_limit(S: npt.ArrayLike, dof: npt.ArrayLike, confidence: float) -> np.ndarray:
    """One-sided upper confidence limit of a PSD estimate: ``S dof / chi2.ppf(1 - confidence, dof)``.

    Parameters
    ----------
    S : array_like
        Estimate, u**2/Hz.
    dof : array_like
        Its equivalent degrees of freedom (broadcast against ``S``).
    confidence : float
        In [0, 1); 0 returns the estimate itself.

    Returns
    -------
    numpy.ndarray
        u**2/Hz: the estimated quantity lies below it with probability
        ``confidence``.
    """
    S = np.asarray(S, dtype=float)
    if not 0 <= confidence < 1:
        raise ValueError(f"confidence must be in [0, 1), got {confidence!r}")
    if confidence == 0:
        return S.copy()
    return _over_chi2_quantile(S, dof, 1.0 - confidence)


def _over_chi2_quantile(S: np.ndarray, dof: npt.ArrayLike, q: float) -> np.ndarray:
    """``S dof / chi2.ppf(q, dof)``, elementwise."""
    # chi2.ppf(q, nu) = 2 gammaincinv(nu / 2, q): scipy.special, without scipy.stats' 1 s import in every job
    from scipy.special import gammaincinv

    dof = np.asarray(dof, dtype=float)
    nu, inverse = np.unique(dof, return_inverse=True)  # few distinct values: one quantile each
    return S * (nu / (2.0 * gammaincinv(nu / 2.0, q)))[inverse.reshape(dof.shape)]


def lower_limit(S: npt.ArrayLike, dof: npt.ArrayLike, confidence: float) -> np.ndarray:
    """One-sided lower confidence limit of a PSD estimate: ``S dof / chi2.ppf(confidence, dof)``.

    The estimated quantity lies above it with probability ``confidence`` (in
    (0, 1)); ``S`` in u**2/Hz, ``dof`` broadcast against it.
    """
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    return _over_chi2_quantile(np.asarray(S, dtype=float), dof, confidence)


def segment_dof(
    n_pairs: np.ndarray, frequency: np.ndarray, dt: float, T1: float, T2: float
) -> tuple[np.ndarray, np.ndarray]:
    """Equivalent degrees of freedom of Eq. 13 estimates (rows of segments).

    ``(S,)`` away from 0 Hz and Nyquist, and ``(S, F)`` per frequency, halved within half a bandwidth of either; NaN for
    a row without a valid pair at some lag (a fault's).
    """
    K = n_pairs.shape[-1] - 1
    ok = n_pairs.min(axis=-1) > 0
    dof = np.full(n_pairs.shape[0], np.nan)
    dof[ok] = lag_window_dof(n_pairs[ok], dt, T1, T2)
    half = lag_window_bandwidth(K, dt, T1, T2) / 2
    per_f = np.where((frequency < half) | (frequency > frequency[-1] - half), 0.5, 1.0)
    return dof, dof[:, None] * per_f


def segment_upper_limits(
    psd: np.ndarray, n_pairs: np.ndarray, frequency: np.ndarray, dt: float, T1: float, T2: float, confidence: float
) -> tuple[np.ndarray, np.ndarray]:
    """Degrees of freedom and upper ``confidence`` limits of Eq. 13 estimates (rows of segments).

    :func:`lag_window_dof` of each row, halved within half a bandwidth of 0 Hz
    and of Nyquist (:func:`lag_window_bandwidth`), then :func:`upper_limit`.
    A row without a valid pair at some lag (a fault's, which has no
    estimate) gets NaN.

    Returns
    -------
    dof : numpy.ndarray
        ``(S,)``, away from 0 Hz and Nyquist.
    upper : numpy.ndarray
        ``(S, F)``, u**2/Hz.
    """
    ok = n_pairs.min(axis=-1) > 0
    dof, per_f = segment_dof(n_pairs, frequency, dt, T1, T2)
    upper = np.full(np.shape(psd), np.nan)
    upper[ok] = upper_limit(psd[ok], per_f[ok], confidence)
    return dof, upper


def estimate_noise_normals(rng: np.random.Generator, n: int, lag_window: np.ndarray, pad_factor: int) -> np.ndarray:
    """Draw standard normals on the Eq. 13 grid correlated across frequency as Eq. 13 estimates' errors are.

    An estimate's error is the transform of its ACF errors through the lag window,
    ``e(f) = sum_{k=-K}^{K} Lambda_k xi_k exp(-j 2 pi f k dt)``; with ``xi_k = xi_{-k}`` independent, its
    covariance is ``sum_k Lambda_k**2 [cos(2 pi (f1 - f2) k dt) + cos(2 pi (f1 + f2) k dt)]``: the
    lag-window estimator's for a PSD smooth over the window's bandwidth (Priestley 1981, Eq. 6.2.124), the
    second term the doubled variance near 0 Hz and Nyquist (the halved dof of :func:`segment_dof`). Each
    frequency's draw is divided by its standard deviation.

    Parameters
    ----------
    rng : numpy.random.Generator
    n : int
        Rows to draw.
    lag_window : numpy.ndarray
        ``Lambda_k`` on lags ``0..K`` (:func:`tropobound.spectral.window.langel`).
    pad_factor : int
        The grid's zero padding (:func:`tropobound.spectral.psd.frequency_grid`).

    Returns
    -------
    numpy.ndarray
        ``(n, K pad_factor + 1)``.
    """
    import scipy.fft as sfft

    w = np.asarray(lag_window, dtype=float)
    K = w.size - 1
    M = 2 * K * pad_factor
    c = np.zeros((n, M))
    c[:, : K + 1] = w * rng.standard_normal((n, K + 1))
    c[:, M - K :] = c[:, 1 : K + 1][:, ::-1]
    theta = 2.0 * np.pi * np.arange(M // 2 + 1)[:, None] * np.arange(1, K + 1)[None, :] / M
    sd = np.sqrt(w[0] ** 2 + 4.0 * (np.cos(theta) ** 2) @ (w[1:] ** 2))
    return sfft.rfft(c, axis=-1).real / sd
