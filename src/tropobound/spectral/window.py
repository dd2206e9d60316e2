"""The Langel tapering window of Gallon, Joerger & Pervan (2026), Eq. 11-12.

The window multiplies a sample autocorrelation function (ACF) before its
Fourier transform (Eq. 13). It is one on ``|tau| <= T1`` (the mission
duration: lags the Kalman filter actually uses are left untouched), zero for
``|tau| >= T2``, and falls smoothly in between, which limits the spectral
leakage of a truncated ACF.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["DEFAULT_T1_S", "DEFAULT_T2_S", "langel"]

#: Default mission duration T1: 18 h, the longest commercial flight on record
#: (paper, Section 4.3).
DEFAULT_T1_S = 18 * 3600.0


#: Default end of the taper T2 = 2 T1, the ratio of the paper's Figure 2
#: (T1 = 7 h, T2 = 14 h).
DEFAULT_T2_S = 36 * 3600.0


def langel(tau: npt.ArrayLike, T1: float, T2: float) -> np.ndarray:
    """Langel window Lambda(tau, T1, T2), Eq. 11-12.

    Parameters
    ----------
    tau : array_like
        Lag times, s. Negative and positive lags are both accepted; the
        window is even in ``tau``.
    T1 : float
        Half-width of the flat top, s (the mission duration). Must be > 0.
    T2 : float
        Lag at and beyond which the window is zero, s. Must satisfy
        ``T2 > T1``.

    Returns
    -------
    numpy.ndarray
        Window values in [0, 1], same shape as ``tau``.

    Notes
    -----
    For ``T1 < |tau| < T2``, with ``eta = 1 + 2 (T2 - |tau|) / (T1 - T2)``
    (which runs from -1 at ``|tau| = T1`` to +1 at ``|tau| = T2``),

    ``Lambda = 1 / (exp(4 eta / (1 - eta**2)) + 1)``.

    Eq. 11 writes the negative-lag branch as ``1 - 1/(exp(4 eta'/(1-eta'^2)) + 1)``
    with ``eta' = 1 - 2 (T1 + tau)/(T1 - T2)``; since ``eta' = -eta(|tau|)`` and
    the logistic function satisfies ``1 - s(x) = s(-x)``, this equals the
    positive branch at ``|tau|``, so the window is even. The end points
    ``eta = -1`` and ``eta = +1`` are evaluated as their limits, 1 and 0.
    """
    if not (T1 > 0 and T2 > T1):
        raise ValueError(f"Langel window needs 0 < T1 < T2, got T1={T1!r}, T2={T2!r}")
    a = np.abs(np.asarray(tau, dtype=float))
    out = np.zeros_like(a)
    out[a <= T1] = 1.0
    taper = (a > T1) & (a < T2)
    eta = 1.0 + 2.0 * (T2 - a[taper]) / (T1 - T2)
    with np.errstate(over="ignore", divide="ignore"):
        out[taper] = 1.0 / (np.exp(4.0 * eta / (1.0 - eta**2)) + 1.0)
    return out
