"""The actual error covariance of a truth given as a PSD (Eq. 4, 10, 23) or as a measured series.

Through the filter's error impulse response.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = [
    "error_covariance_from_psd",
    "driven_outer_sum",
    "error_covariance_from_series",
    "error_covariances_from_series",
    "error_moments_from_series",
]


def error_covariance_from_psd(h: np.ndarray, f: np.ndarray, psd: np.ndarray, dt: float) -> np.ndarray:
    """Error covariance for a true input of two-sided PSD ``psd`` (Eq. 4, 23): ``int H S H^H df``.

    ``H(f) = sum_k h[k] exp(-j 2 pi f k dt)``; the integral over
    ``[-f_N, f_N]`` is twice the trapezoid over ``[0, f_N]`` of the real part.
    """
    k = np.arange(h.shape[0])
    Hf = np.exp(-2j * np.pi * np.outer(f, k) * dt) @ h  # (F, n)
    integrand = np.einsum("fi,fj->fij", Hf, Hf.conj()).real * psd[:, None, None]
    return 2.0 * np.trapezoid(integrand, f, axis=0)


def _lag_gram(h: np.ndarray) -> np.ndarray:
    """``G[d] = sum_l h[l] h[l+d]^T + (its transpose for d > 0)``, ``d = 0..L-1``, by FFT: ``(L, n, n)``."""
    from scipy import fft as sfft

    L = h.shape[0]
    nf = sfft.next_fast_len(2 * L, real=True)
    Hf = sfft.rfft(h, nf, axis=0)  # (F, n)
    C = sfft.irfft(np.einsum("fi,fj->fij", Hf.conj(), Hf), nf, axis=0)[:L]  # C[d, i, j] = sum_l h[l, i] h[l+d, j]
    G = C + np.swapaxes(C, 1, 2)
    G[0] = C[0]
    return G


@lru_cache(maxsize=8)
def _filter_gram(shape: tuple[int, int], data: bytes) -> np.ndarray:
    """:func:`_lag_gram` of the filter ``h`` given by its bytes, once per filter: every segment drives the same one."""
    G = _lag_gram(np.frombuffer(data).reshape(shape))
    G.flags.writeable = False
    return G


def driven_outer_sum(
    h: np.ndarray, u: np.ndarray, G: np.ndarray | None = None, T: np.ndarray | None = None
) -> np.ndarray:
    """``sum_{k=L}^{N-1} e[k] e[k]^T`` for the FIR output ``e[k] = sum_{l<L} h[l] u[k-l]``, without forming ``e``.

    The sum over the whole zero-padded convolution is ``sum_d T[d] G[d]``,
    with ``T[d] = sum_j u[j] u[j+d]`` the lagged products of ``u``
    (:func:`tropobound.spectral.acf.lagged_products`) and ``G`` the lag Gram
    matrices of ``h`` (:func:`_lag_gram`); from it are taken the ``L``
    outputs of the transient and the ``L - 1`` past the end, which need only
    the first and last ``L`` samples. Exact to rounding, at the cost of one
    ``N log L`` transform and ``O(L n**2)``, instead of ``n`` convolutions of
    length ``N``.

    Parameters
    ----------
    h : numpy.ndarray
        Impulse response, ``(L, n)``.
    u : numpy.ndarray
        Input without gaps, ``N > 2 L`` samples, units u.
    G : numpy.ndarray, optional
        :func:`_lag_gram` of ``h`` (computed when absent).
    T : numpy.ndarray, optional
        Lagged products of ``u`` to at least lag ``L - 1`` (computed when
        absent): several filters driven by one series share them.

    Returns
    -------
    numpy.ndarray
        ``(n, n)``, units u**2 times those of ``h`` squared.
    """
    from tropobound.spectral.acf import convolve, lagged_products

    u = np.asarray(u, dtype=float)
    L, N = h.shape[0], u.size
    if N <= 2 * L:
        raise ValueError(f"need more than 2 L = {2 * L} samples, got {N}")
    G = _lag_gram(h) if G is None else G
    T = lagged_products(u, max_lag=L - 1) if T is None else T[:L]
    head = convolve(u[:L, None], h)[:L]  # outputs 0..L-1 (the transient)
    tail = convolve(u[N - L :, None], h)[L:]  # outputs N..N+L-2 (past the end)
    return np.tensordot(T, G, axes=1) - head.T @ head - tail.T @ tail


def error_covariance_from_series(h: np.ndarray, u: np.ndarray, max_gap: int = 12) -> tuple[np.ndarray, int]:
    """Sample covariance of the error when the filter is driven by a measured residual series.

    Gaps of at most ``max_gap`` epochs are bridged linearly (a filter would
    coast through them); longer gaps split the series into runs. The first
    ``len(h)`` outputs of each run (the transient) are dropped. The error
    ``e[k] = sum_l h[l] u[k-l]`` itself is never formed: its sum of outer
    products is :func:`driven_outer_sum`. One filter of
    :func:`error_covariances_from_series`.

    Returns
    -------
    P : numpy.ndarray
        Sample covariance (n x n) of the error, about zero (the error of an
        unbiased filter on a zero-mean input).
    n_used : int
        Samples it is based on.

    Raises
    ------
    ValueError
        When no run is longer than twice the filter.
    """
    out = error_covariances_from_series((h,), u, max_gap)[0]
    if out is None:
        raise ValueError("no run of the series is long enough for the filter's transient")
    return out


def error_covariances_from_series(
    hs: tuple[np.ndarray, ...], u: np.ndarray, max_gap: int = 12, remove_mean: bool = True
) -> list[tuple[np.ndarray, int] | None]:
    """:func:`error_covariance_from_series` of several filters driven by one series.

    The runs, their bridging and their lagged products (to the longest
    filter) are computed once for all filters. A filter for which no run is
    longer than twice its length gets None. With ``remove_mean`` False the
    series drives the filters with its mean kept, and the result is the
    error's sample second moment (a bias's response included). Both come
    from one pass: :func:`error_moments_from_series`.
    """
    moments = error_moments_from_series(hs, u, max_gap)
    return [None if r is None else (r[0] if remove_mean else r[1], r[2]) for r in moments]


def error_moments_from_series(
    hs: tuple[np.ndarray, ...], u: np.ndarray, max_gap: int = 12
) -> list[tuple[np.ndarray, np.ndarray, int] | None]:
    """Return the error's sample covariance (mean removed) and second moment (mean kept) of several filters.

    The filters are driven by one series, in one pass.

    With ``y`` the series less its mean ``m``, each filter's error over the
    summed outputs ``k = L .. N-1`` of a run is ``e[k] + m s`` (``s = sum_l
    h[l]``, the filter's DC gain as truncated), so the kept moment is
    ``sum e e^T + m (E s^T + s E^T) + (N - L) m**2 s s^T`` with ``E = sum_k
    e[k] = sum_l h[l] sum_{j=L-l}^{N-1-l} y[j]``: window sums of ``y`` from
    its prefix sums. The mean-removed sum is :func:`driven_outer_sum`.

    Returns
    -------
    list of (P_removed, P_kept, n_used) or None
        Per filter: (n x n) in the input's units squared, and the samples used;
        None when no run is longer than twice the filter.
    """
    from tropobound.spectral.acf import lagged_products

    x = np.asarray(u, dtype=float)
    m = float(np.nanmean(x))
    x = x - m
    idx = np.flatnonzero(np.isfinite(x))
    cut = np.flatnonzero(np.diff(idx) > max_gap + 1)
    starts = np.concatenate([[idx[0]], idx[cut + 1]])
    stops = np.concatenate([idx[cut] + 1, [idx[-1] + 1]])
    grams = [_filter_gram(h.shape, np.ascontiguousarray(h, dtype=float).tobytes()) for h in hs]
    acc = [np.zeros((h.shape[1], h.shape[1])) for h in hs]
    kept = [np.zeros((h.shape[1], h.shape[1])) for h in hs]
    n_used = [0] * len(hs)
    for a, b in zip(starts, stops):
        usable = [k for k, h in enumerate(hs) if b - a > 2 * h.shape[0]]
        if not usable:
            continue
        seg = x[a:b]
        ok = np.isfinite(seg)
        seg = np.interp(np.arange(seg.size), np.flatnonzero(ok), seg[ok])
        T = lagged_products(seg, max_lag=max(hs[k].shape[0] for k in usable) - 1)
        c = np.concatenate([[0.0], np.cumsum(seg)])
        N = seg.size
        for k in usable:
            h = hs[k]
            L = h.shape[0]
            P = driven_outer_sum(h, seg, grams[k], T)
            lags = np.arange(L)
            E = h.T @ (c[N - lags] - c[L - lags])
            s = h.sum(axis=0)
            acc[k] += P
            kept[k] += P + m * (np.outer(E, s) + np.outer(s, E)) + (N - L) * m**2 * np.outer(s, s)
            n_used[k] += N - L
    return [(P / n, K / n, n) if n else None for P, K, n in zip(acc, kept, n_used)]
