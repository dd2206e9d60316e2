"""PSD of a tapered sample ACF (paper, Eq. 13), with prewhitening for gapped series.

Convention, everywhere in tropobound: power spectral densities are
**two-sided**, in (units of the series)**2/Hz (m^2/Hz for tropospheric
residuals), on frequencies from 0 to the Nyquist frequency ``1/(2 dt)``. The
variance of the series is the integral of the PSD over ``[-f_N, f_N]``.

Why :func:`segment_psds` prewhitens by default. With random missing epochs the set of valid pairs changes
from lag to lag, so the sample ACF of ``x`` carries an estimation error
that is nearly white across lags, of a size set by the *total* variance
of the series. Its transform is a flat noise floor. A tropospheric PSD
falls by five or six decades from 0 Hz to Nyquist, so near Nyquist that
floor is comparable to the signal: segment estimates scatter by several
times the true value, some below zero, and the envelope (a maximum)
keeps the high ones, inflating the bound and moving its tau. The
prewhitened series has a nearly flat spectrum and a variance tens of
times smaller, so the same gap-induced error is small against its PSD at
every frequency; the recolouring convolution is smooth in lag, so it
shapes that error like the signal's own spectrum instead of spreading it
flat. This is the classical prewhitening of lag-window estimators
(Blackman & Tukey 1958; Percival & Walden 1993, Section 6.5), done in the
lag domain so that Eq. 13 is applied unchanged: for an AR(1)-like series
the recoloured ACF has the expectation of the true ACF (``R_e`` is then
short, so the truncation at ``K'`` loses nothing), and without gaps it
agrees with the direct estimate to within its own scatter.
``benchmarks/gap_estimator.py`` measures both estimators on the synthetic
fleet against its generating truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.fft as sfft

from tropobound.spectral.acf import convolve, sample_acf
from tropobound.spectral.window import langel

__all__ = [
    "PSD_CONVENTION",
    "max_lag_samples",
    "frequency_grid",
    "psd_from_acf",
    "SegmentSpectrum",
    "lag01",
    "recolour_acf",
    "segment_psds",
    "segment_psd",
    "welch_psd",
    "periodogram_psd",
    "log_bins",
    "UNSTABLE_BINS_PER_DECADE",
    "unstable_bin_edges",
    "binned_periodogram",
]

PSD_CONVENTION = "two-sided"


def max_lag_samples(T2: float, dt: float) -> int:
    """Return the number of lags ``K`` such that ``K dt >= T2`` (the window is zero beyond)."""
    return int(np.ceil(T2 / dt - 1e-9))


def frequency_grid(max_lag: int, dt: float, pad_factor: int = 4) -> np.ndarray:
    """Frequencies (Hz) of :func:`psd_from_acf`: ``0, df, ..., f_N`` with ``df = 1/(2 K dt pad_factor)``."""
    return sfft.rfftfreq(2 * max_lag * pad_factor, dt)


def psd_from_acf(
    R: npt.ArrayLike,
    dt: float,
    T1: float,
    T2: float,
    pad_factor: int = 4,
    workers: int | None = None,
) -> np.ndarray:
    """Fourier transform of the Langel-windowed ACF, Eq. 13, in discrete time.

    ``S(f) = dt * sum_{k=-K}^{K} Lambda(k dt; T1, T2) R[|k|] exp(-j 2 pi f k dt)``

    Parameters
    ----------
    R : array_like
        ACF at lags ``0..K`` samples along the last axis, units u**2. Lags
        beyond ``T2`` are multiplied by zero.
    dt : float
        Sample interval, s.
    T1, T2 : float
        Window parameters, s (see :func:`tropobound.window.langel`).
    pad_factor : int
        Zero-padding of the lag sequence; the frequency grid spacing is
        ``1/(2 K dt pad_factor)`` (see :func:`frequency_grid`).
    workers : int, optional
        Threads for ``scipy.fft``.

    Returns
    -------
    numpy.ndarray
        Two-sided PSD, u**2/Hz, on :func:`frequency_grid`. Real-valued: the
        windowed ACF is even.

    Notes
    -----
    Parseval: the mean of ``S`` over the full circular grid (both signs of
    frequency) times the sample rate equals ``R[0]``.
    """
    R = np.asarray(R, dtype=float)
    K = R.shape[-1] - 1
    if K < 1:
        raise ValueError("need at least two lags")
    w = langel(np.arange(K + 1) * dt, T1, T2)
    M = 2 * K * pad_factor
    c = np.zeros(R.shape[:-1] + (M,))
    rw = R * w
    c[..., : K + 1] = rw
    c[..., M - K :] = rw[..., 1:][..., ::-1]
    return dt * sfft.rfft(c, axis=-1, workers=workers).real


@dataclass(frozen=True)
class SegmentSpectrum:
    """PSD estimates of one segment, or of a stack of segments (leading axis).

    Attributes
    ----------
    psd : numpy.ndarray
        Two-sided PSD, u**2/Hz, on ``frequency``; shape ``(..., F)``.
    frequency : numpy.ndarray
        Hz, 0 to Nyquist, shape ``(F,)``.
    acf : numpy.ndarray
        The ACF that was windowed and transformed, lags ``0..K``, u**2.
    n_pairs : numpy.ndarray
        Valid pairs per lag of the series ``acf`` was estimated from.
    prewhiten_phi : float or numpy.ndarray
        Coefficient of the prewhitening filter ``1 - phi z^-1`` (0 for the
        direct estimator).
    n_valid : int or numpy.ndarray
        Valid samples in the segment.
    """

    psd: np.ndarray
    frequency: np.ndarray
    acf: np.ndarray
    n_pairs: np.ndarray
    prewhiten_phi: float | np.ndarray
    n_valid: int | np.ndarray


def lag01(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Variance and lag-one autocorrelation of each row (NaN gaps allowed)."""
    ok = np.isfinite(x)
    n0 = ok.sum(axis=-1)
    y = np.where(ok, x, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        y -= np.where(ok, (y.sum(axis=-1) / n0)[..., None], 0.0)  # gaps stay exactly zero
        n1 = (ok[..., 1:] & ok[..., :-1]).sum(axis=-1)
        r0 = np.einsum("...i,...i->...", y, y) / n0
        r1 = np.einsum("...i,...i->...", y[..., 1:], y[..., :-1]) / n1  # a zero factor drops a pair with a gap
        return r0, np.where(r0 > 0, np.nan_to_num(r1) / r0, 0.0)


def recolour_acf(Re: np.ndarray, phi: float, max_lag: int) -> np.ndarray:
    """ACF of ``x`` from the ACF of its prewhitened series ``e[i] = x[i] - phi x[i-1]``.

    Since ``1/|1 - phi exp(-j w)|**2 = sum_m h[m] exp(-j w m)`` with
    ``h[m] = phi**|m| / (1 - phi**2)``, ``R_x = h * R_e`` (a convolution over
    lags). ``Re`` holds lags ``0..K'``; lags beyond ``K'`` are taken as zero.

    Returns
    -------
    numpy.ndarray
        ``R_x`` at lags ``0..max_lag``.
    """
    Kp = Re.size - 1
    full = np.concatenate([Re[:0:-1], Re])  # lags -K'..K'
    m = np.arange(-(Kp + max_lag), Kp + max_lag + 1)
    h = phi ** np.abs(m) / (1.0 - phi**2)
    conv = convolve(full, h)
    off = 2 * Kp + max_lag  # index of lag 0 in the full convolution
    return conv[off : off + max_lag + 1]


def segment_psds(
    X: npt.ArrayLike,
    dt: float,
    T1: float,
    T2: float,
    *,
    estimator: str = "prewhitened",
    pad_factor: int = 4,
    phi_max: float | None = None,
    workers: int | None = None,
) -> SegmentSpectrum:
    """PSD of each row of ``X``: sample ACF, Langel window, Fourier transform (Eq. 11-13).

    Parameters
    ----------
    X : array_like
        Segments as rows, shape ``(S, N)``, units u, uniform step ``dt``;
        NaN marks a missing epoch, so shorter segments are NaN-padded.
    dt : float
        Sample interval, s.
    T1, T2 : float
        Window parameters, s.
    estimator : {"prewhitened", "direct"}
        How the ACF fed to Eq. 13 is estimated. ``"direct"``: the sample ACF
        of ``x`` (:func:`tropobound.acf.sample_acf`). ``"prewhitened"``
        (default): the sample ACF of the prewhitened series
        ``e[i] = x[i] - phi x[i-1]`` (a pair is valid when both epochs are),
        with ``phi`` the lag-one autocorrelation of the segment (clipped to
        ``[-phi_max, phi_max]``), recoloured in the lag domain by
        :func:`recolour_acf` over ``K' = K + 4 tau_phi/dt`` lags
        (``tau_phi = -dt/ln phi``). With ``phi = 0`` both estimators coincide.
        Either way Eq. 13 (Langel window, Fourier transform) is then applied.
    pad_factor : int
        Zero padding of the windowed ACF (frequency grid density).
    phi_max : float, optional
        Clip for the prewhitening coefficient; default ``exp(-dt/T2)``, a
        filter time constant of at most the lag range: prewhitening only has to
        flatten the spectrum over the lags the window keeps, and a longer time
        constant would amplify the truncation of ``R_e`` (by ``1/(1 - phi**2)``).
        A row whose recoloured variance disagrees with its sample variance by
        more than 50 % (a segment the AR(1) prewhitener does not suit) falls
        back to the direct estimator (``prewhiten_phi`` 0).
    workers : int, optional
        Threads for ``scipy.fft``.

    Returns
    -------
    SegmentSpectrum
        With a leading axis of length ``S``. ``acf`` is the ACF that was
        windowed and transformed; ``n_pairs`` the valid pairs per lag of the
        series it was estimated from (``x`` for ``"direct"``, ``e`` for
        ``"prewhitened"``).

    Raises
    ------
    ValueError
        If a segment has a lag up to ``K = T2/dt`` without any valid pair.

    Notes
    -----
    Why the estimator is prewhitened by default: see the module's docstring.
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    if X.ndim != 2:
        raise ValueError("segment_psds takes a 2-D array of segments (rows)")
    K = max_lag_samples(T2, dt)
    if np.any((n_valid := np.isfinite(X).sum(axis=-1)) < 2):
        raise ValueError("a segment has fewer than two valid samples")
    if estimator == "direct":
        R, n_pairs = sample_acf(X, K, workers=workers)
        phi = np.zeros(X.shape[0])
    elif estimator == "prewhitened":
        R, n_pairs, phi = _prewhitened_acf(X, K, dt, float(np.exp(-dt / T2)) if phi_max is None else phi_max, workers)
    else:
        raise ValueError(f"unknown estimator {estimator!r}: use 'prewhitened' or 'direct'")
    empty = np.any(n_pairs == 0, axis=-1)
    if empty.any():
        raise ValueError(f"segment {int(np.flatnonzero(empty)[0])}: some lags up to {K} samples have no valid pair")
    S, f = psd_from_acf(R, dt, T1, T2, pad_factor, workers), frequency_grid(K, dt, pad_factor)
    return SegmentSpectrum(psd=S, frequency=f, acf=R, n_pairs=n_pairs, prewhiten_phi=phi, n_valid=n_valid)


def _prewhitened_acf(X: np.ndarray, K: int, dt: float, phi_max: float, workers: int | None):
    """Return the ``"prewhitened"`` estimator of :func:`segment_psds`.

    The ACF (lags 0..K), valid pairs per lag and the prewhitening coefficient of each row; a row the AR(1) prewhitener
    does not suit gets the direct one.
    """
    r0, phi = lag01(X)
    phi = np.clip(phi, -phi_max, phi_max)
    with np.errstate(divide="ignore"):
        tau_phi = np.where((np.abs(phi) > 0) & (np.abs(phi) < 1), -dt / np.log(np.abs(phi)), 0.0)
    need = K + np.ceil(4 * tau_phi / dt).astype(int)
    Kp = int(min(need.max(), X.shape[-1] - 2))
    if Kp < K:
        raise ValueError(f"segments of {X.shape[-1]} epochs are too short for {K} lags")
    E = np.full_like(X, np.nan)
    E[:, 1:] = X[:, 1:] - phi[:, None] * X[:, :-1]
    # e has a nearly flat spectrum: single-precision FFTs lose nothing here
    Re, ne = sample_acf(E, Kp, dtype=np.float32, workers=workers)
    R = np.empty((X.shape[0], K + 1))
    for i in range(X.shape[0]):
        usable = np.flatnonzero(ne[i] == 0)
        top = min(int(need[i]), Kp, (int(usable[0]) - 1) if usable.size else Kp)
        R[i] = recolour_acf(Re[i, : max(top, K) + 1], float(phi[i]), K)
    n_pairs = ne[:, : K + 1]
    bad = ~(np.abs(R[:, 0] / np.where(r0 > 0, r0, np.nan) - 1) <= 0.5)
    if bad.any():
        R[bad], n_pairs[bad] = sample_acf(X[bad], K, workers=workers)
        phi[bad] = 0.0
    return R, n_pairs, phi


def segment_psd(x: npt.ArrayLike, dt: float, T1: float, T2: float, **kwargs) -> SegmentSpectrum:
    """:func:`segment_psds` of a single 1-D segment (scalars for ``phi`` and ``n_valid``)."""
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError("segment_psd takes a 1-D series")
    s = segment_psds(x[None, :], dt, T1, T2, **kwargs)
    return SegmentSpectrum(
        psd=s.psd[0],
        frequency=s.frequency,
        acf=s.acf[0],
        n_pairs=s.n_pairs[0],
        prewhiten_phi=float(s.prewhiten_phi[0]),
        n_valid=int(s.n_valid[0]),
    )


def _two_sided(S1: np.ndarray, nfft: int) -> np.ndarray:
    """Scipy's one-sided density (interior bins doubled) back to the two-sided one on ``0..f_N``."""
    S = np.array(S1, dtype=float, copy=True)
    stop = -1 if nfft % 2 == 0 else None  # the Nyquist bin, when present, is not doubled
    S[..., 1:stop] *= 0.5
    return S


def welch_psd(
    x: npt.ArrayLike, dt: float, segments: int = 4, window: str = "hann", detrend: str | bool = "constant"
) -> tuple[np.ndarray, np.ndarray]:
    """Welch PSD (:func:`scipy.signal.welch`), **two-sided**, u**2/Hz on ``0..1/(2 dt)``.

    The series (last axis) is cut into segments of ``N / segments`` samples
    (rounded down to a fast FFT length) overlapping by half, each tapered by
    ``window`` and detrended. Averaging trades frequency resolution (lowest
    frequency ``1/(nperseg dt)``) for variance: about ``2 segments - 1``
    averages, so about twice that in degrees of freedom per ordinate.
    Unstable processes (flicker, random walk) have no ACF to transform
    (Section 5.2), which is why their PSD comes from periodograms.
    """
    from scipy import signal  # here, not at the top: scipy.signal costs a job that needs none of it ~1 s

    x = np.asarray(x)
    nperseg = sfft.prev_fast_len(max(int(x.shape[-1] // segments), 8), real=True)
    f, S1 = signal.welch(
        x,
        fs=1.0 / dt,
        window=window,
        nperseg=nperseg,
        noverlap=nperseg // 2,
        detrend=detrend,
        scaling="density",
        axis=-1,
    )
    return f, _two_sided(S1, nperseg)


def periodogram_psd(
    x: npt.ArrayLike, dt: float, window: str = "hann", detrend: str | bool = "constant"
) -> tuple[np.ndarray, np.ndarray]:
    """Periodogram of the whole record (:func:`scipy.signal.periodogram`), **two-sided**, u**2/Hz on ``0..f_N``.

    Resolution ``1/(N dt)``; each ordinate has two degrees of freedom
    (exponentially distributed about the true PSD), so it is meant to be
    averaged in frequency (:func:`log_bins`) before it is bounded.
    """
    from scipy import signal  # here, not at the top: scipy.signal costs a job that needs none of it ~1 s

    x = np.asarray(x)
    f, S1 = signal.periodogram(x, fs=1.0 / dt, window=window, detrend=detrend, scaling="density", axis=-1)
    return f, _two_sided(S1, x.shape[-1])


def log_bins(f: npt.ArrayLike, S: npt.ArrayLike, per_decade: int = 10) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Average PSD ordinates in log-spaced frequency bins (Daniell smoothing on a log axis).

    Bins are ``per_decade`` per decade from the lowest non-zero frequency to
    the highest; the zero frequency is dropped (the mean is removed). Each
    bin's value is the mean of its ordinates, placed at their mean
    frequency; empty bins are dropped. A bin of ``n`` Welch ordinates has
    about ``n`` times their degrees of freedom.

    Returns
    -------
    f_bin : numpy.ndarray
        Mean frequency of each bin, Hz.
    S_bin : numpy.ndarray
        Mean PSD, same units as ``S`` (leading axes kept).
    n : numpy.ndarray
        Ordinates per bin.
    """
    f = np.asarray(f, dtype=float)
    S = np.asarray(S, dtype=float)
    pos = f > 0
    f, S = f[pos], S[..., pos]
    n_bins = max(int(np.ceil(np.log10(f[-1] / f[0]) * per_decade)), 1)
    edges = np.geomspace(f[0], f[-1], n_bins + 1)
    idx = np.clip(np.searchsorted(edges, f, side="right") - 1, 0, n_bins - 1)
    n = np.bincount(idx, minlength=n_bins)
    keep = n > 0
    fb = np.bincount(idx, weights=f, minlength=n_bins)[keep] / n[keep]
    flat = S.reshape(-1, S.shape[-1])
    Sb = np.stack([np.bincount(idx, weights=row, minlength=n_bins)[keep] for row in flat]) / n[keep]
    return fb, Sb.reshape(S.shape[:-1] + (int(keep.sum()),)), n[keep]


#: Log bins per decade of the unstable segments' periodograms (as the IMU path's default).
UNSTABLE_BINS_PER_DECADE = 10


def unstable_bin_edges(dt: float, f_min: float = 1e-9, per_decade: int = UNSTABLE_BINS_PER_DECADE) -> np.ndarray:
    """Log-spaced bin edges (Hz) shared by every segment of a fleet: ``f_N 10**(-k / per_decade)`` down to ``f_min``.

    Anchored at Nyquist so that every batch, whatever its records' lengths,
    bins on the same grid and envelopes of different batches merge bin by bin.
    """
    f_n = 0.5 / dt
    k = int(np.ceil(np.log10(f_n / f_min) * per_decade))
    return f_n * 10.0 ** (-np.arange(k, -1, -1) / per_decade)


def binned_periodogram(
    x: npt.ArrayLike, dt: float, edges: npt.ArrayLike, window: str = "hann"
) -> tuple[np.ndarray, np.ndarray]:
    """Two-sided periodogram of a gappy series, averaged in the bins ``edges`` (Hz).

    The mean of the valid samples is removed and gaps are set to zero
    before :func:`periodogram_psd`; the PSD is then divided by the fraction
    of the taper's energy on valid samples (the usual correction for a gapped
    record: unbiased for white noise, approximate otherwise). Ordinates at
    0 Hz are dropped; a bin holding no ordinate is NaN.

    Returns
    -------
    S_bin : numpy.ndarray
        Mean PSD per bin, u**2/Hz (NaN where empty).
    n : numpy.ndarray
        Ordinates per bin.
    """
    from scipy import signal  # here, not at the top: scipy.signal costs a job that needs none of it ~1 s

    x = np.asarray(x, dtype=float)
    edges = np.asarray(edges, dtype=float)
    ok = np.isfinite(x)
    y = np.where(ok, x - (x[ok].mean() if ok.any() else 0.0), 0.0)
    w = signal.get_window(window, x.size)
    f, S = periodogram_psd(y, dt, window=window, detrend=False)
    S = S / max(float(np.sum(w**2 * ok) / np.sum(w**2)), 1e-12)
    pos = f > 0
    idx = np.searchsorted(edges, f[pos], side="right") - 1
    idx[f[pos] == edges[-1]] = edges.size - 2  # Nyquist: the last bin's closed end
    inside = (idx >= 0) & (idx < edges.size - 1)
    nb = edges.size - 1
    n = np.bincount(idx[inside], minlength=nb)
    total = np.bincount(idx[inside], weights=S[pos][inside], minlength=nb)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, total / n, np.nan), n
