"""FOGM model whose PSD bounds the envelope at every frequency (paper, Eq. 6, 18-19).

The bound is fitted and checked on the *sampled* (aliased) PSD of the FOGM,
``FOGM.sampled_psd(f, dt)``, because the envelope is estimated from data
sampled every ``dt`` and the Kalman filter that uses the model runs at that
interval (its ``phi``, ``q`` reproduce exactly that sampled process).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize_scalar

from .models import FOGM

__all__ = [
    "BoundViolation",
    "BoundFit",
    "min_sigma",
    "frontier",
    "margins_db",
    "check_bound",
    "fit_fogm",
    "TAU_CRITERIA",
]

TAU_CRITERIA = ("min_sigma", "min_log_excess", "fixed")


class BoundViolation(RuntimeError):
    """A model PSD lies below the envelope it is meant to bound."""


def _unit_psd(f: np.ndarray, tau: float, dt: float) -> np.ndarray:
    return FOGM(1.0, tau).sampled_psd(f, dt)


def min_sigma(envelope: npt.ArrayLike, f: npt.ArrayLike, dt: float, tau: float) -> float:
    """Smallest sigma (m) such that ``FOGM(sigma, tau).sampled_psd(f, dt) >= envelope`` on the grid.

    The PSD is linear in ``sigma**2``, so the answer is
    ``sqrt(max_f envelope(f) / g_tau(f))`` with ``g_tau`` the unit-variance
    PSD, nudged up by ulps until the inequality holds in floating point.
    Frequencies where the envelope is <= 0 constrain nothing.
    """
    env = np.asarray(envelope, dtype=float)
    f = np.asarray(f, dtype=float)
    g = _unit_psd(f, tau, dt)
    s2 = max(float(np.max(env / g)), 0.0)
    sigma = float(np.sqrt(s2))
    for _ in range(64):
        if np.all(FOGM(sigma, tau).sampled_psd(f, dt) >= env):
            return sigma
        sigma = float(np.nextafter(sigma, np.inf))
    raise BoundViolation("could not reach the envelope in floating point")  # pragma: no cover


def frontier(envelope: npt.ArrayLike, f: npt.ArrayLike, dt: float, taus: npt.ArrayLike) -> np.ndarray:
    """Smallest bounding sigma (m) for each correlation time in ``taus`` (s)."""
    return np.array([min_sigma(envelope, f, dt, float(t)) for t in np.asarray(taus, dtype=float)])


def margins_db(model_psd: npt.ArrayLike, envelope: npt.ArrayLike) -> np.ndarray:
    """``10 log10(model / envelope)`` per frequency, dB; ``+inf`` where the envelope is <= 0."""
    m = np.asarray(model_psd, dtype=float)
    e = np.asarray(envelope, dtype=float)
    out = np.full(e.shape, np.inf)
    pos = e > 0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        out[pos] = 10.0 * np.log10(m[pos] / e[pos])
    out[pos & ~(m > 0)] = -np.inf
    return out


def check_bound(model_psd: npt.ArrayLike, envelope: npt.ArrayLike, f: npt.ArrayLike) -> tuple[float, float]:
    """Verify ``model >= envelope`` at every grid frequency (Eq. 19).

    Returns
    -------
    min_margin_db : float
        Smallest margin, dB (0 where the bound touches the envelope).
    at_frequency : float
        Frequency of that margin, Hz.

    Raises
    ------
    BoundViolation
        If the model lies below the envelope at any frequency; the message
        names the worst frequency and its deficit.
    """
    m = np.asarray(model_psd, dtype=float)
    e = np.asarray(envelope, dtype=float)
    f = np.asarray(f, dtype=float)
    below = m < e
    marg = margins_db(m, e)
    i = int(np.argmin(marg))
    if below.any():
        j = int(np.argmax(np.where(below, e - m, -np.inf)))
        raise BoundViolation(
            f"model PSD below the envelope at {int(below.sum())} of {f.size} frequencies; "
            f"worst at {f[j]:.6g} Hz: model {m[j]:.6g} < envelope {e[j]:.6g} m2/Hz ({marg[j]:.3g} dB)"
        )
    return float(marg[i]), float(f[i])


@dataclass(frozen=True)
class BoundFit:
    """A fitted FOGM bound and the (tau, smallest sigma) frontier it was chosen from."""

    sigma: float
    tau: float
    criterion: str
    min_margin_db: float
    margin_frequency: float
    frontier_tau: np.ndarray
    frontier_sigma: np.ndarray

    @property
    def model(self) -> FOGM:
        return FOGM(self.sigma, self.tau)


def _log_excess(env: np.ndarray, f: np.ndarray, dt: float, tau: float) -> float:
    s = min_sigma(env, f, dt, tau)
    pos = env > 0
    return float(np.mean(np.log10(FOGM(s, tau).sampled_psd(f[pos], dt) / env[pos])))


def fit_fogm(
    envelope: npt.ArrayLike,
    f: npt.ArrayLike,
    dt: float,
    *,
    criterion: str = "min_sigma",
    tau: float | None = None,
    tau_grid: npt.ArrayLike | None = None,
) -> BoundFit:
    """Fit the tightest FOGM bound of an envelope and check it.

    Parameters
    ----------
    envelope : array_like
        Two-sided PSD envelope, m^2/Hz, on ``f``.
    f : array_like
        Frequency grid, Hz (0 to Nyquist).
    dt : float
        Sample interval of the data and of the filter, s.
    criterion : {"min_sigma", "min_log_excess", "fixed"}
        How tau is chosen on the frontier. ``"min_sigma"`` (default): the
        frontier point of smallest sigma, i.e. the bounding FOGM of least
        variance, which directly minimises the filter's predicted variance
        for measurements averaged over long times. ``"min_log_excess"``: the
        point whose PSD is closest to the envelope on average in dB over the
        grid (tightest in shape). ``"fixed"``: use ``tau`` as given.
    tau : float, optional
        Correlation time, s, for ``criterion="fixed"``.
    tau_grid : array_like, optional
        Correlation times, s, of the exported frontier; default 200 values
        log-spaced from ``2 dt`` to ``1e3 / f[1]``.

    Returns
    -------
    BoundFit

    Raises
    ------
    BoundViolation
        If the final model does not bound the envelope at every frequency.
    """
    env = np.asarray(envelope, dtype=float)
    f = np.asarray(f, dtype=float)
    if criterion not in TAU_CRITERIA:
        raise ValueError(f"unknown tau criterion {criterion!r}; choose from {TAU_CRITERIA}")
    if not np.any(env > 0):
        raise ValueError("the envelope is nowhere positive: nothing to bound")
    if tau_grid is None:
        tau_grid = np.geomspace(2 * dt, 1e3 / f[1], 200)
    taus = np.asarray(tau_grid, dtype=float)
    sig = frontier(env, f, dt, taus)
    if criterion == "fixed":
        if tau is None or not tau > 0:
            raise ValueError("criterion 'fixed' needs a positive tau (s)")
        best_tau = float(tau)
    else:
        if criterion == "min_sigma":
            obj = lambda t: min_sigma(env, f, dt, t)  # noqa: E731
            vals = sig
        else:
            obj = lambda t: _log_excess(env, f, dt, t)  # noqa: E731
            vals = np.array([_log_excess(env, f, dt, t) for t in taus])
        i = int(np.argmin(vals))
        lo, hi = taus[max(i - 1, 0)], taus[min(i + 1, taus.size - 1)]
        res = minimize_scalar(lambda lt: obj(float(np.exp(lt))), bounds=(np.log(lo), np.log(hi)), method="bounded",
                              options={"xatol": 1e-6})
        best_tau = float(np.exp(res.x)) if res.fun <= vals[i] else float(taus[i])
    best_sigma = min_sigma(env, f, dt, best_tau)
    margin, at = check_bound(FOGM(best_sigma, best_tau).sampled_psd(f, dt), env, f)
    return BoundFit(best_sigma, best_tau, criterion, margin, at, taus, sig)
