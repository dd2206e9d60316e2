"""The bound in the form the user's filter reads: white noise + random walk pairs that still bound.

kalibr, OpenVINS, VINS-Fusion and RTKLIB take a two-parameter noise model: white noise of density ``n``
(two-sided PSD ``n**2``, u**2/Hz; kalibr's ``*_noise_density``, VINS-Fusion's ``acc_n``/``gyr_n``) and a random walk
of driving PSD ``q = K**2`` (the walk's PSD ``(K / (2 pi f))**2``; kalibr's ``*_random_walk``, VINS-Fusion's
``acc_w``/``gyr_w``, RTKLIB's ``stats-prntrop`` in m/sqrt(s)). In discrete time at interval ``dt`` (kalibr's
convention) the white sequence has sd ``n / sqrt(dt)`` and the walk's increments sd ``K sqrt(dt)``.

A pair bounds a model when its sampled PSD, ``n**2 + q g(f)`` with ``g(f) = dt**2 / (4 sin(pi f dt)**2)`` the unit
walk's, lies on or above the model's at every frequency of ``(0, f_N]``. :func:`dominance` makes that a finite set
of linear constraints on ``(n**2, q)`` that imply it everywhere, not only on a grid: on each interval of a dense
grid, the pair's least value (``g`` decreases) must reach the model's greatest (white, FOGM and random walk
decrease with ``f``; a line peaks at its ``f0``), and below the grid's lowest frequency the walk must reach the
model's value at 0 Hz; ``q`` at least the model's own walk's ``K**2``. The tightest pair by a linear criterion is
then a two-variable linear program (:func:`tightest_pair`, ``scipy.optimize.linprog``); the pairs on the frontier
(:func:`pair_frontier`) are ``n**2(q) = max(need - q g)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from tropobound.noise.models import FOGM, NoiseModel, RandomWalk, SpectralLine, SumModel, WhiteNoise, model_components

__all__ = [
    "Pair",
    "Dominance",
    "dominance",
    "tightest_pair",
    "pair_frontier",
    "random_walk_only",
    "dense_grid",
    "line_peak",
]

#: Points per decade of the grid the constraints are set on (besides each line's f0).
POINTS_PER_DECADE = 400


@dataclass(frozen=True)
class Pair:
    """White noise + random walk, the two parameters a VIO or GNSS engine takes.

    Attributes
    ----------
    density : float
        White noise density ``n``, u/sqrt(Hz) (two-sided PSD ``n**2``).
    random_walk : float
        Random walk ``K``, u/s/sqrt(Hz) (= u/sqrt(s)): the density of the walk's derivative (PSD ``K**2``).
    """

    density: float
    random_walk: float

    @property
    def model(self) -> SumModel:
        """The pair as a noise model (:class:`~tropobound.noise.models.SumModel`)."""
        return SumModel((WhiteNoise(self.density**2), RandomWalk(self.random_walk)))

    def discrete(self, dt: float) -> dict:
        """Return the pair at sample interval ``dt`` (s) as kalibr discretises it.

        The white sequence's sd ``n / sqrt(dt)`` and the walk's increment sd ``K sqrt(dt)``.
        """
        return {"dt_s": dt, "white_sd": self.density / np.sqrt(dt), "random_walk_sd": self.random_walk * np.sqrt(dt)}


@dataclass(frozen=True)
class Dominance:
    """Linear constraints ``n**2 + q g >= need`` (each row) and ``q >= q_min`` that make a pair bound a model."""

    g: np.ndarray
    need: np.ndarray
    q_min: float

    def holds(self, pair: Pair, rtol: float = 0.0) -> bool:
        """Whether ``pair`` meets every constraint (within ``rtol`` of ``need``)."""
        lhs = pair.density**2 + pair.random_walk**2 * self.g
        return bool(np.all(lhs >= self.need * (1 - rtol)) and pair.random_walk**2 >= self.q_min * (1 - rtol))


def dense_grid(f_low: float, dt: float, lines: Sequence[float] = ()) -> np.ndarray:
    """Log-spaced frequencies from ``f_low`` to Nyquist (Hz), :data:`POINTS_PER_DECADE` a decade, and each ``f0``."""
    f_n = 0.5 / dt
    n = max(int(np.ceil(np.log10(f_n / f_low) * POINTS_PER_DECADE)), 2)
    f = np.geomspace(f_low, f_n, n)
    return np.unique(np.concatenate([f, [x for x in lines if f_low < x < f_n]]))


def line_peak(line: SpectralLine, dt: float) -> float:
    """Return the frequency (Hz) where a line's sampled PSD peaks: a little below ``f0`` for a damped resonance.

    The sampled PSD rises to one peak and falls on ``[0, f_N]``; the peak is found by ``scipy.optimize``'s bounded
    scalar search, then compared with ``f0`` itself.
    """
    from scipy.optimize import minimize_scalar

    f_n = 0.5 / dt
    lo, hi = line.f0 * max(1.0 - 4.0 * line.zeta, 1e-3), min(line.f0 * (1.0 + line.zeta), f_n)
    res = minimize_scalar(
        lambda x: -line.sampled_psd(np.array([x]), dt)[0],
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-12 * line.f0},
    )
    cands = [res.x, min(line.f0, f_n)]
    return float(max(cands, key=lambda x: line.sampled_psd(np.array([x]), dt)[0]))


def _unit_walk(f: np.ndarray, dt: float) -> np.ndarray:
    return RandomWalk(1.0).sampled_psd(f, dt)


def _sup_on_intervals(model: NoiseModel, edges: np.ndarray, dt: float) -> tuple[np.ndarray, float]:
    """Return the model's greatest sampled PSD on each ``[edges[i], edges[i+1]]`` and on ``[0, edges[0]]``.

    Less its random walk, returned apart as ``K**2``. White, FOGM and walk decrease with ``f`` on ``[0, f_N]``;
    a line is taken at both ends and at its ``f0`` when inside.
    """
    lo, hi = np.concatenate([[0.0], edges[:-1]]), edges
    sup = np.zeros(lo.size)
    k2 = 0.0
    for c in model_components(model):
        kind = c["kind"]
        if kind == "white":
            sup += c["level"]
        elif kind == "fogm":
            sup += FOGM(c["sigma"], c["tau"]).sampled_psd(lo, dt)
        elif kind == "random_walk":
            k2 += c["K"] ** 2
        elif kind == "line":
            line = SpectralLine(c["sigma"], c["f0"], c["zeta"])
            peak = line_peak(line, dt)
            ends = np.maximum(line.sampled_psd(lo, dt), line.sampled_psd(hi, dt))
            inside = (lo < peak) & (peak < hi)
            sup += np.where(inside, np.maximum(ends, line.sampled_psd(np.array([peak]), dt)[0]), ends)
        else:
            raise ValueError(f"no dominance rule for a {kind!r} component")
    return sup, k2


def dominance(model: NoiseModel, f: np.ndarray, dt: float) -> Dominance:
    """Return the constraints under which a pair's sampled PSD lies on or above ``model``'s on all of ``(0, f_N]``.

    ``f`` is an increasing grid (Hz) ending at Nyquist (:func:`dense_grid`). On ``[f_i, f_i+1]`` the pair is at
    least ``n**2 + q g(f_i+1)`` and the model at most its supremum there; on ``(0, f_0]`` the pair is at least
    ``n**2 + q g(f_0)``. Where the model has a walk of its own (``K**2``), ``q >= K**2`` and the rows ask for the
    rest: ``n**2 + (q - K**2) g >= sup(rest)``, i.e. ``need = sup(rest) + K**2 g``.
    """
    f = np.asarray(f, dtype=float)
    sup, k2 = _sup_on_intervals(model, f, dt)
    g = _unit_walk(f, dt)  # each interval's right end: g's least value there
    return Dominance(g, sup + k2 * g, k2)


def _stacked(doms: Sequence[Dominance]) -> Dominance:
    return Dominance(
        np.concatenate([d.g for d in doms]), np.concatenate([d.need for d in doms]), max(d.q_min for d in doms)
    )


def tightest_pair(doms: Sequence[Dominance], cost_white: float, cost_walk: float) -> Pair:
    """Return the pair of least ``cost_white n**2 + cost_walk q`` that meets every constraint of every ``doms``.

    A two-variable linear program (``scipy.optimize.linprog``, HiGHS) in scaled variables; the solution is then
    raised, if it must be, until every constraint holds exactly in floating point.
    """
    from scipy.optimize import linprog

    d = _stacked(doms)
    s_n = float(d.need.max())
    s_q = max(float(np.max(d.need / d.g)), d.q_min, 1e-300)
    res = linprog(
        [cost_white * s_n, cost_walk * s_q],
        A_ub=-np.column_stack([np.full(d.g.size, s_n), d.g * s_q]),
        b_ub=-d.need,
        bounds=[(0, None), (d.q_min / s_q, None)],
        method="highs",
    )
    if not res.success:
        raise ValueError(f"no white + random-walk pair bounds the model: {res.message}")
    n2, q = max(res.x[0], 0.0) * s_n, max(res.x[1] * s_q, d.q_min)
    short = np.max(d.need / (n2 + q * d.g))
    scale = max(short, 1.0) * (1 + 1e-12)  # the program's tolerance: both raised by the worst shortfall
    return Pair(float(np.sqrt(n2 * scale)), float(np.sqrt(q * scale)))


def random_walk_only(doms: Sequence[Dominance]) -> Pair:
    """Return the least random walk (no white noise) that meets every constraint: ``q = max(need / g)``."""
    d = _stacked(doms)
    q = max(float(np.max(d.need / d.g)), d.q_min) * (1 + 1e-12)
    return Pair(0.0, float(np.sqrt(q)))


def pair_frontier(doms: Sequence[Dominance], n: int = 41) -> pd.DataFrame:
    """Return the pairs of the frontier, columns ``density`` and ``random_walk``.

    For ``n`` walks from the least allowed to the walk alone (log-spaced), the least white density that completes
    a bound.
    """
    d = _stacked(doms)
    q_hi = random_walk_only(doms).random_walk ** 2
    q_lo = max(d.q_min, q_hi * 1e-8)
    q = np.geomspace(q_lo, q_hi, n)
    n2 = np.maximum(np.max(d.need[None, :] - q[:, None] * d.g[None, :], axis=1), 0.0) * (1 + 1e-12)
    return pd.DataFrame({"density": np.sqrt(n2), "random_walk": np.sqrt(q)})
