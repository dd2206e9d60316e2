"""The Kalman check's drive of one segment: both moments in one pass, against two passes and a bare scipy baseline.

A year of 5-min residuals (2 % gaps, a 2 cm mean) drives the worked example's error impulse
response. Printed, medians of ``--repeat`` runs in this process:

- ``error_moments_from_series`` (one pass: the mean-removed covariance and the mean-kept moment);
- the previous way, two drives (``error_covariances_from_series`` with the mean removed, then kept);
- a bare baseline: ``scipy.signal.fftconvolve`` of each run with the impulse response and the sum of
  outer products of the error, mean removed and kept (two convolutions);

their ratios, and the largest relative difference between the one-pass and the baseline moments.

Run:  .venv/bin/python benchmarks/kalman_drive.py [--repeat 7] [--taps 400]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy import signal
from timing import median_time  # benchmarks/timing.py

from tropobound.noise.kalman import (
    error_covariances_from_series,
    error_impulse_response,
    error_moments_from_series,
    gnss_example,
    steady_state,
)
from tropobound.noise.models import FOGM

DT = 300.0


def baseline(h: np.ndarray, u: np.ndarray, max_gap: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Both moments by direct FFT convolution of each run (the outputs past each run's transient)."""
    m = np.nanmean(u)
    idx = np.flatnonzero(np.isfinite(u))
    cut = np.flatnonzero(np.diff(idx) > max_gap + 1)
    starts, stops = np.concatenate([[idx[0]], idx[cut + 1]]), np.concatenate([idx[cut] + 1, [idx[-1] + 1]])
    L = h.shape[0]
    P0, Pk, n = 0.0, 0.0, 0
    for a, b in zip(starts, stops):
        if b - a <= 2 * L:
            continue
        seg = u[a:b]
        ok = np.isfinite(seg)
        seg = np.interp(np.arange(seg.size), np.flatnonzero(ok), seg[ok])
        for kept in (False, True):
            e = signal.fftconvolve((seg if kept else seg - m)[:, None], h, axes=0)[L : seg.size]
            if kept:
                Pk = Pk + e.T @ e
            else:
                P0 = P0 + e.T @ e
        n += seg.size - L
    return P0 / n, Pk / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--taps", type=int, default=400)
    args = ap.parse_args()
    ex = gnss_example(FOGM(0.10, 6 * 3600.0), DT)
    K, _ = steady_state(ex.design)
    h = error_impulse_response(ex, K, args.taps)
    rng = np.random.default_rng(0)
    u = 0.02 + 0.05 * rng.standard_normal(105120)
    u[rng.random(u.size) < 0.02] = np.nan
    one = median_time(lambda: error_moments_from_series((h,), u, 12), args.repeat)
    two = median_time(
        lambda: (error_covariances_from_series((h,), u, 12, True), error_covariances_from_series((h,), u, 12, False)),
        args.repeat,
    )
    base = median_time(lambda: baseline(h, u), args.repeat)
    ((P0, Pk, _),) = error_moments_from_series((h,), u, 12)
    B0, Bk = baseline(h, u)
    diff = max(np.abs(P0 - B0).max() / np.abs(B0).max(), np.abs(Pk - Bk).max() / np.abs(Bk).max())
    print(f"one year of 5-min data, {h.shape[0]} taps x {h.shape[1]} states, medians of {args.repeat}:")
    print(f"  one pass (error_moments_from_series)     {1e3 * one:8.1f} ms")
    print(f"  two drives (mean removed, then kept)     {1e3 * two:8.1f} ms   ratio {two / one:5.2f}")
    print(f"  bare scipy.signal.fftconvolve, both      {1e3 * base:8.1f} ms   ratio {base / one:5.2f}")
    print(f"  largest relative difference from the baseline: {diff:.2e}")


if __name__ == "__main__":
    main()
