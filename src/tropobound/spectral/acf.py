"""Sample autocorrelation function (ACF) of gapped series (paper, Section 4.3, step 1).

Missing epochs are NaN. The estimator divides each lag's sum of products by
the number of valid pairs at that lag, so it is unbiased for every lag that
has at least one valid pair, whatever the pattern of gaps.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import scipy.fft as sfft
import xarray as xr

__all__ = ["convolve", "lagged_products", "sample_acf", "acf", "sample_interval_s"]


def sample_interval_s(times: np.ndarray) -> float:
    """Uniform sample interval, s, of a datetime64 (or seconds) coordinate (its first step)."""
    t = np.asarray(times)
    if t.size < 2:
        raise ValueError("need at least two epochs")
    d = np.diff(t)
    if np.issubdtype(d.dtype, np.timedelta64):
        return float(d[0] / np.timedelta64(1, "s"))
    return float(d[0])


#: Above this product of lengths :func:`convolve` transforms; at or below it, the direct sum is faster.
DIRECT_CONVOLUTION_MAX = 4_000_000


def convolve(a: npt.ArrayLike, b: npt.ArrayLike, axis: int = 0) -> np.ndarray:
    """Full linear convolution of ``a`` and ``b`` along ``axis``, the other axes broadcast.

    What ``scipy.signal.fftconvolve(a, b, axes=axis)`` returns, by the
    product of ``scipy.fft`` transforms of a fast length (``np.convolve``
    for two short 1-D inputs): scipy.signal would cost every job that
    convolves about a second of imports. Length ``a.shape[axis] +
    b.shape[axis] - 1`` along ``axis``.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n = a.shape[axis] + b.shape[axis] - 1
    if a.ndim == b.ndim == 1 and a.size * b.size <= DIRECT_CONVOLUTION_MAX:
        return np.convolve(a, b, mode="full")
    nfft = sfft.next_fast_len(n, real=True)
    spec = sfft.rfft(a, nfft, axis=axis) * sfft.rfft(b, nfft, axis=axis)
    return np.take(sfft.irfft(spec, nfft, axis=axis), np.arange(n), axis=axis)


def _block_length(max_lag: int) -> int:
    # Overlap-save block: several times the lag range keeps the transform
    # short (cost ~ N log(max_lag)) while the K-sample overlap stays a small
    # fraction of each block.
    return max(1024, 8 * max_lag)


def lagged_products(
    a: npt.ArrayLike, b: npt.ArrayLike | None = None, max_lag: int = 0, workers: int | None = None
) -> np.ndarray:
    """Sum of lagged products ``c[k] = sum_i a[i] b[i + k]`` for ``0 <= k <= max_lag``.

    Computed along the last axis by overlap-save block FFTs (``scipy.fft``):
    the series is cut into blocks of ``B`` samples, each block is correlated
    with the same block extended by ``max_lag`` samples, and the block
    spectra are summed before a single inverse transform. The result equals
    the full-length FFT correlation to rounding, at a cost proportional to
    ``N log(max_lag)`` rather than ``N log N``. The computation runs in the
    floating type of ``a`` (float32 input stays float32).

    Parameters
    ----------
    a, b : array_like
        Real arrays of the same shape, time along the last axis. ``b``
        defaults to ``a`` (autocorrelation). No NaN allowed: zero-fill gaps
        and pass the mask separately.
    max_lag : int
        Largest lag, in samples.
    workers : int, optional
        Threads for ``scipy.fft``.

    Returns
    -------
    numpy.ndarray
        Shape ``a.shape[:-1] + (max_lag + 1,)``.
    """
    a = np.asarray(a)
    if not np.issubdtype(a.dtype, np.floating):
        a = a.astype(float)
    b = a if b is None else np.asarray(b, dtype=a.dtype)
    if a.shape != b.shape:
        raise ValueError(f"shapes differ: {a.shape} and {b.shape}")
    n = a.shape[-1]
    K = int(max_lag)
    if K < 0 or K >= n:
        raise ValueError(f"max_lag must be in [0, {n - 1}], got {max_lag}")
    B = min(_block_length(K), n)
    nb = -(-n // B)
    L = sfft.next_fast_len(B + K, real=True)
    lead = a.shape[:-1]
    # Blocks laid out at the transform length directly, so scipy.fft need not pad.
    blocks_a = np.zeros(lead + (nb, L), a.dtype)
    flat = np.zeros(lead + (nb * B,), a.dtype)
    flat[..., :n] = a
    blocks_a[..., :B] = flat.reshape(lead + (nb, B))
    ext = np.zeros(lead + (nb * B + K,), a.dtype)
    ext[..., :n] = b
    blocks_b = np.zeros(lead + (nb, L), a.dtype)
    blocks_b[..., : B + K] = np.lib.stride_tricks.sliding_window_view(ext, B + K, axis=-1)[..., ::B, :]
    A = sfft.rfft(blocks_a, axis=-1, workers=workers, overwrite_x=True)
    Bf = sfft.rfft(blocks_b, axis=-1, workers=workers, overwrite_x=True)
    spec = np.einsum("...jf,...jf->...f", A.conj(), Bf)
    return sfft.irfft(spec, L, axis=-1, workers=workers)[..., : K + 1]


def sample_acf(
    x: npt.ArrayLike,
    max_lag: int,
    *,
    demean: bool = True,
    dtype: npt.DTypeLike = np.float64,
    workers: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Unbiased sample ACF of a series with NaN gaps.

    ``R[k] = sum_{i in P_k} y[i] y[i+k] / n[k]`` where ``P_k`` is the set of
    valid pairs at lag ``k``, ``n[k] = |P_k|`` and ``y`` is ``x`` minus its
    mean over valid samples (when ``demean``).

    Parameters
    ----------
    x : array_like
        Series, time along the last axis, units u; NaN marks a missing epoch.
    max_lag : int
        Largest lag, in samples.
    demean : bool
        Remove the mean of the valid samples first (default). The sample mean
        biases every lag by about ``-var(mean)``, which is negligible for
        records many correlation times long.
    dtype : dtype
        Floating type of the FFTs of the data (the pair counts are always
        exact). Single precision (relative rounding ~1e-7 of ``R[0]`` per lag)
        suffices only for series with a flat spectrum, such as prewhitened
        ones; keep double precision for a PSD spanning many decades.
    workers : int, optional
        Threads for ``scipy.fft``.

    Returns
    -------
    R : numpy.ndarray
        ACF at lags ``0..max_lag`` samples, units u**2. NaN where a lag has
        no valid pair.
    n_pairs : numpy.ndarray
        Number of valid pairs per lag (int64).
    """
    x = np.asarray(x, dtype=float)
    valid = np.isfinite(x)
    if demean:
        count = valid.sum(axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(valid, x, 0.0).sum(axis=-1, keepdims=True) / count
        y = np.where(valid, x - mean, 0.0)
    else:
        y = np.where(valid, x, 0.0)
    s = lagged_products(y.astype(dtype, copy=False), max_lag=max_lag, workers=workers).astype(float)
    if valid.all():
        n_pairs = np.broadcast_to(x.shape[-1] - np.arange(max_lag + 1), s.shape).astype(np.int64)
    else:
        # Pair counts are integers <= N: single precision FFTs (relative
        # rounding ~1e-7 N << 0.5 for any N below 10**6) give them exactly.
        counts = lagged_products(
            valid.astype(np.float32 if x.shape[-1] < 10**6 else float), max_lag=max_lag, workers=workers
        )
        n_pairs = np.rint(counts).astype(np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        R = np.where(n_pairs > 0, s / np.maximum(n_pairs, 1), np.nan)
    return R, n_pairs


def acf(da: xr.DataArray, max_lag: int, dim: str = "time") -> xr.Dataset:
    """Sample ACF of a DataArray along ``dim`` (see :func:`sample_acf`).

    Parameters
    ----------
    da : xarray.DataArray
        Series with a uniform ``dim`` coordinate (datetime64 or seconds).
    max_lag : int
        Largest lag, in samples.
    dim : str
        Time dimension.

    Returns
    -------
    xarray.Dataset
        ``acf`` (units of ``da`` squared) and ``n_pairs`` on a new ``lag``
        dimension whose coordinate is the lag in seconds.
    """
    dt = sample_interval_s(da[dim].values)
    R, n = sample_acf(da.transpose(..., dim).values, max_lag)
    other = [d for d in da.dims if d != dim]
    units = da.attrs.get("units", "1")
    lag = xr.DataArray(np.arange(max_lag + 1) * dt, dims="lag", attrs={"units": "s", "long_name": "lag"})
    coords = {d: da[d] for d in other if d in da.coords}
    coords["lag"] = lag
    return xr.Dataset(
        {
            "acf": (other + ["lag"], R, {"units": f"{units}2", "long_name": "sample autocorrelation"}),
            "n_pairs": (other + ["lag"], n, {"units": "1", "long_name": "number of valid pairs"}),
        },
        coords=coords,
    )
