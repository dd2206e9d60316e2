"""Biases: what a zero-mean bound does not cover, and the budget it leaves.

A FOGM is zero-mean: it bounds the residual's fluctuations, not its mean.
The PSD stage removes each segment's mean before the ACF (Eq. 13), and the
Kalman check drives the filters with mean-removed residuals, so a
tropospheric model's bias (e.g. MOPS's -1.5 to -4.8 cm at the Arizona
stations) is outside both. This module measures it and propagates it:

- the *segment bias bound* ``b_seg``: the largest ``|mean|`` over the
  non-fault segments (per station, and over the fleet);
- the *window bias bound* ``b_win``: the largest ``|mean|`` over a moving
  window of ``T1`` (``window.T1_s``), a slowly varying bias that a segment
  mean averages away (it also holds the FOGM's own slow excursions, so it is
  an upper figure);
- the filter's steady-state response to a constant residual ``b``:
  ``e = H(0) b`` with ``H(0) = sum_k h[k]`` (Eq. 4 at f = 0), whose outer
  product ``b**2 H(0) H(0)^T`` is the *bias term* a designer adds to the
  model's predicted covariance.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["window_mean_max", "bias_bounds", "bias_term"]


def window_mean_max(x: np.ndarray, window: int) -> float:
    """Largest ``|mean|`` of ``x`` over a moving window of ``window`` samples (NaN: missing), m.

    A window counts with at least half its samples valid; a series shorter
    than the window gives its own ``|mean|``. NaN for a series with no valid
    sample.
    """
    x = np.asarray(x, dtype=float)
    if not np.isfinite(x).any():
        return float("nan")
    w = max(int(window), 1)
    if x.size <= w:
        return float(abs(np.nanmean(x)))
    m = pd.Series(x).rolling(w, min_periods=max(1, w // 2)).mean().to_numpy()
    return float(np.nanmax(np.abs(m)))


def bias_bounds(segments: pd.DataFrame) -> tuple[dict, pd.DataFrame]:
    """Return the fleet's and each station's bias bounds from the segment table (non-fault segments).

    Parameters
    ----------
    segments : pandas.DataFrame
        ``segments.csv``: ``station``, ``segment``, ``in_envelope``,
        ``mean_m`` and ``max_abs_window_mean_m``.

    Returns
    -------
    fleet : dict
        ``segment_mean_m`` and ``window_mean_m`` (the bounds, m), and the
        station and segment setting each.
    stations : pandas.DataFrame
        Per station: ``max_abs_segment_mean_m``, ``max_abs_window_mean_m``,
        ``mean_of_segment_means_m``; largest segment bias first.
    """
    s = segments[segments["in_envelope"].astype(bool)].copy()
    s["abs_mean"] = s["mean_m"].abs()
    table = (
        s.groupby("station", sort=False)
        .agg(
            max_abs_segment_mean_m=("abs_mean", "max"),
            max_abs_window_mean_m=("max_abs_window_mean_m", "max"),
            mean_of_segment_means_m=("mean_m", "mean"),
        )
        .reset_index()
        .sort_values("max_abs_segment_mean_m", ascending=False, kind="stable")
        .reset_index(drop=True)
    )
    if s.empty:
        return {"segment_mean_m": 0.0, "window_mean_m": 0.0}, table
    i = s["abs_mean"].idxmax()
    j = s["max_abs_window_mean_m"].idxmax()
    fleet = {
        "segment_mean_m": float(s.loc[i, "abs_mean"]),
        "segment_mean_where": {"station": str(s.loc[i, "station"]), "segment": int(s.loc[i, "segment"])},
        "window_mean_m": float(s.loc[j, "max_abs_window_mean_m"]),
        "window_mean_where": {"station": str(s.loc[j, "station"]), "segment": int(s.loc[j, "segment"])},
    }
    return fleet, table


def bias_term(h: np.ndarray, b: float) -> np.ndarray:
    """``b**2 H(0) H(0)^T``: the filter error's second moment from a constant residual ``b`` (m), steady state.

    ``h`` (taps x n) is the error's impulse response to the zenith residual
    (:func:`tropobound.noise.kalman.error_impulse_response`), so its DC gain
    is ``H(0) = sum_k h[k]``.
    """
    g = np.asarray(h, dtype=float).sum(axis=0)
    return float(b) ** 2 * np.outer(g, g)
