"""The calibration statistics: held-out scores and their noise correction, and the lift that covers a level.

With a confidence: Wilks's order statistic, the generalized Pareto tail, or the largest score.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from tropobound.config_types import BoundTailSection
from tropobound.errors import ConfigError
from tropobound.tolerance import (
    TailFit,
    coverage_at_confidence,
    deconvolved_scores,
    order_statistic_rank,
    percent,
    score_noise,
    tail_fit,
    tail_units_needed,
    units_needed,
)

__all__ = [
    "SPLITS",
    "FitFunction",
    "HeldOutUnit",
    "tail_min_units",
    "INTEGRITY_LEVEL",
    "PRICE_LEVELS",
    "TAIL_CAVEAT",
    "METHODS",
    "Calibration",
    "leave_one_out",
    "conformal_rank",
    "SPREAD_BINS",
    "SPREAD_FLOOR",
    "spread_shape",
    "calibrate",
    "lift_at",
    "covered",
]


#: What a held-out unit is (plural), and the new unit the coverage statement speaks of.
_UNITS = {
    "station": ("stations", "a new station of the same population"),
    "station_year": ("station-years", "a new year of one of the fleet's stations"),
    "recording": ("recordings", "a new recording of the same sensor model"),
    "station_season": ("station-seasons", "a new station's season of the same population"),
}


#: What a held-out unit is, in the words of the coverage statement.
SPLITS = {k: f"{plural} ({new})" for k, (plural, new) in _UNITS.items()}


#: The fitting function the calibration calls: envelope (m2/Hz) -> (model, its sampled PSD on the same grid).
FitFunction = Callable[[np.ndarray], tuple[object, np.ndarray]]


@dataclass(frozen=True)
class HeldOutUnit:
    """One held-out unit and its score against the bound fitted without it.

    Attributes
    ----------
    split : str
        A key of :data:`SPLITS`.
    unit : str
        The station (or recording).
    record_year : int
        The record year of a station-year unit (-1 otherwise).
    score_db : float
        ``max_f 10 log10(E(f) / B(f))``, dB: by how much the bound fitted
        without the unit must be raised for the unit to lie under it at every
        frequency (negative: it lies under by that much). With a lift shape
        ``w``, ``max_f 10 log10(E(f) / B(f)) / w(f)``: the lift where ``w = 1``.
    worst_frequency : float
        Where the score is reached, Hz.
    sets_envelope : bool
        Whether the unit sets the fleet envelope somewhere (then the bound
        without it was refitted; otherwise it is the fleet bound).
    channel : str
        The IMU channel (``""`` for the fleet).
    frequency, bound, held_out, training : numpy.ndarray or None
        For units that set the envelope: Hz, the refitted bound's sampled PSD,
        the unit's envelope and the others' envelope (m2/Hz).
    corrected_db : float or None
        The score with the estimation noise's share of the units' spread taken out
        (:func:`tropobound.tolerance.deconvolved_scores`), dB: what the calibration takes for the score of the
        unit's true PSD. None where the scores are not corrected (upper confidence limits, the IMU's recordings,
        or no degrees of freedom).
    """

    split: str
    unit: str
    record_year: int
    score_db: float
    worst_frequency: float
    sets_envelope: bool
    channel: str = ""
    frequency: np.ndarray | None = field(default=None, repr=False)
    bound: np.ndarray | None = field(default=None, repr=False)
    held_out: np.ndarray | None = field(default=None, repr=False)
    training: np.ndarray | None = field(default=None, repr=False)
    corrected_db: float | None = None

    @property
    def calibration_db(self) -> float:
        """The score the lift is set from: ``corrected_db`` where the scores were corrected, else ``score_db``."""
        return self.score_db if self.corrected_db is None else self.corrected_db

    @property
    def margin_db(self) -> np.ndarray:
        """Margin of the refitted bound over the unit's envelope per frequency, dB (refitted units)."""
        from tropobound.noise.bound import margins_db

        return margins_db(self.bound, self.held_out)


def tail_min_units(tail: BoundTailSection) -> int:
    """Return the fewest units a tail fit takes with ``bound.tail`` (:func:`tropobound.tolerance.tail_units_needed`)."""
    return tail_units_needed(tail.min_exceedances)


#: The levels of the price curve (:func:`tropobound.stages.coverage.records.price_curve`): from 95 % to 1 - 1e-5.
PRICE_LEVELS = (0.95, 0.99, 0.999, 0.9999, 0.99999)


#: Levels from which a claim the units cannot support is an error whatever ``coverage_strict`` says: integrity levels.
INTEGRITY_LEVEL = 0.99


#: What the tail's confidence was measured on (docs/tail.md), said with every level set by the tail from 0.999 on.
TAIL_CAVEAT = (
    "the tail's confidence was checked by Monte Carlo on bounded and log-normal populations, where it holds; on a "
    "population with a heavy minority (a tenth of the stations with a Pareto(4) factor, or 2 % with a Pareto(2) "
    "one) it held in only 30 to 90 % of fleets from 0.999 on, as it does without the estimation noise: a tail no "
    "heavier than exponential is assumed, for want of the few units that show such a share (docs/tail.md)"
)


#: How the lift was set: the method named in the record, the report and the CLI.
METHODS = {
    "none": "not calibrated (the paper's bound)",
    "rank": "order statistics (Wilks): the k-th smallest corrected score",
    "tail": "a generalized Pareto tail of the corrected scores, its quantile the largest in the joint likelihood "
    "region",
    "largest": "the largest corrected score (the level requested cannot be supported by these units)",
}


@dataclass(frozen=True)
class Calibration:
    """The calibration of one bound: every unit's score, the lift, the level it supports and with what confidence.

    Attributes
    ----------
    units : list of HeldOutUnit
    requested : float or None
        ``bound.coverage`` (None: not calibrated, the paper's bound).
    rank : int
        The order statistic taken (0 when not calibrated, nothing is held out, or the tail set the lift).
    quantile_db : float
        The corrected score (or the tail's upper limit) the method gives, dB.
    applied_db : float
        ``max(0, quantile_db)``: the lift of the fleet bound's PSD, dB.
    reached : float
        The coverage of a new unit's true PSD the applied lift supports with ``confidence``.
    reachable : float
        The highest level the order statistics of these units support with ``confidence`` (the largest score's).
    warning : str
        Why the requested level was not reached (``""`` when it was).
    channel : str
    shape : numpy.ndarray or None
        The lift's shape ``w(f)`` over the fit's frequencies (:func:`spread_shape`); None: uniform.
    confidence : float
        ``bound.confidence``: the probability, over the draw of the fitted units, that the statement holds.
    method : str
        A key of :data:`METHODS`.
    kappa : float
        The share of the scores' spread kept by the noise correction (1: none taken out).
    corrected : bool
        Whether the scores were corrected for the estimation noise (the statement is then about true PSDs).
    tail : TailFit or None
        The tail fit, where it set the lift.
    """

    units: list[HeldOutUnit]
    requested: float | None
    rank: int
    quantile_db: float
    applied_db: float
    reached: float
    reachable: float
    warning: str = ""
    channel: str = ""
    shape: np.ndarray | None = field(default=None, repr=False)
    confidence: float = 0.95
    method: str = "none"
    kappa: float = 1.0
    corrected: bool = False
    tail: TailFit | None = field(default=None, repr=False)

    @property
    def lift_db(self) -> np.ndarray | float:
        """The lift per frequency, dB: ``applied_db`` times the shape (``applied_db`` when uniform)."""
        return self.applied_db if self.shape is None else self.applied_db * self.shape

    @property
    def n_units(self) -> int:
        """Units held out one at a time."""
        return len(self.units)

    @property
    def split(self) -> str:
        """What the units are (a key of :data:`SPLITS`; ``"station"`` when there is none)."""
        return self.units[0].split if self.units else "station"

    @property
    def caveat(self) -> str:
        """What the statement's confidence rests on beyond the data (``""`` when nothing)."""
        return TAIL_CAVEAT if self.method == "tail" and (self.requested or 0) >= 0.999 else ""

    @property
    def exceedance(self) -> float:
        """``1 - reached``: the probability a new unit's PSD lies above the bound somewhere, as stated."""
        return 1.0 - self.reached

    def statement(self) -> str:
        """Return the coverage claim in words: the level, about which quantity, and with what confidence."""
        what = _UNITS[self.split][1]
        quantity = "a true PSD" if self.corrected else "an estimated PSD"
        level = f"at least {percent(self.reached)}, with {percent(self.confidence)} confidence for these units"
        asked = f"requested {percent(self.requested)}" if self.requested else "not calibrated (bound.coverage null)"
        lift = f"lift {self.applied_db:.2f} dB"
        if self.shape is not None:
            lift = f"lift {np.min(self.lift_db):.2f} to {self.applied_db:.2f} dB, shaped by the units' spread"
        how = self._how()
        return (
            f"The probability that {what} has {quantity} below the bound at every frequency of the fit is {level} "
            f"({asked}; {self.n_units} units held out one at a time; {how}; {lift})."
        )

    def _how(self) -> str:
        noise = f"the estimation noise taken out (kappa {self.kappa:.2f})" if self.corrected else "scores as estimated"
        if self.method == "rank":
            return f"order statistics: the {_ordinal(self.rank)} of {self.n_units} scores, {noise}"
        if self.method == "tail" and self.tail is not None:
            t = self.tail
            return (
                f"a generalized Pareto tail over the {t.n_exceedances} largest of {t.n_units} scores (shape "
                f"{t.shape:.2f}, at most {t.max_shape:g}), its 1 - {t.exceedance:.3g} quantile the largest in the "
                f"joint {percent(t.confidence)} likelihood region of shape and scale, {noise}"
            )
        if self.method == "largest":
            return f"the largest score (the level requested cannot be supported), {noise}"
        return noise


def _ordinal(k: int) -> str:
    """Write ``k`` as an ordinal: 1st, 2nd, 3rd, 4th, ..., 11th, 12th, 13th, 21st."""
    suffix = "th" if 10 <= k % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(k % 10, "th")
    return f"{k}{suffix}"


def leave_one_out(rows: np.ndarray) -> tuple[np.ndarray, dict[int, np.ndarray]]:
    """Return the fleet envelope and, for every unit that sets it somewhere, the envelope of all the others.

    The envelope without unit ``i`` is the fleet envelope except where ``i``
    alone holds the maximum, where it is the second largest value: one
    pass over the rows gives every unit's training envelope at once.

    Returns
    -------
    full : numpy.ndarray
        ``rows.max(axis=0)``.
    others : dict of int to numpy.ndarray
        Unit index -> the envelope without it, for the units that set the
        fleet envelope at some frequency; every other unit's is ``full``.
    """
    n, width = rows.shape
    if n == 0:
        return np.full(width, -np.inf), {}
    cols = np.arange(width)
    first = np.argmax(rows, axis=0)
    full = rows[first, cols]
    if n == 1:
        return full, {0: np.full(width, -np.inf)}
    rest = rows.copy()
    rest[first, cols] = -np.inf
    second = rest.max(axis=0)
    alone = full > second
    others = {}
    for i in np.unique(first[alone]):
        sel = alone & (first == i)
        env = full.copy()
        env[sel] = second[sel]
        others[int(i)] = env
    return full, others


def conformal_rank(n: int, level: float) -> int:
    """``ceil((n + 1) level)``: the rank of the score whose lift covers a new unit with probability ``>= level``.

    A value above ``n`` means the level cannot be reached with ``n`` units.
    """
    return int(math.ceil((n + 1) * float(level) - 1e-12))


#: :func:`spread_shape`: the bins of the running median, and the least share of the top lift a frequency gets.
SPREAD_BINS = 5


SPREAD_FLOOR = 0.2


def spread_shape(rows: np.ndarray) -> np.ndarray | None:
    """Return the lift's shape from the units' spread: how much their envelopes differ at each frequency.

    ``w(f)``: the standard deviation over units of ``10 log10 rows`` (dB),
    its running median over :data:`SPREAD_BINS` bins (one unit's narrow
    line does not make its bin the widest), divided by its largest value and
    floored at :data:`SPREAD_FLOOR` (no frequency is left without lift).
    Columns where fewer than two units have data get ``w = 1``.

    Returns None (a uniform lift) with fewer than two units.
    """
    from scipy.ndimage import median_filter

    if rows.shape[0] < 2:
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        db = np.where(rows > 0, 10.0 * np.log10(rows), np.nan)
    have = np.sum(np.isfinite(db), axis=0) >= 2
    sd = np.zeros(rows.shape[1])
    with np.errstate(invalid="ignore"):
        sd[have] = np.nanstd(db[:, have], axis=0, ddof=1)
    sd = median_filter(sd, size=SPREAD_BINS, mode="nearest")
    if not np.any(sd > 0):
        return None
    w = np.maximum(sd / sd.max(), SPREAD_FLOOR)
    w[~have] = 1.0
    return w


def _scores(
    rows: np.ndarray, bounds: np.ndarray, f: np.ndarray, shapes: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Per row: the largest excess of the row over its bound, dB (over the row's lift shape), and where (Hz)."""
    from tropobound.noise.bound import margins_db  # the fit's stack: not for the PSD jobs, which import this module

    excess = -margins_db(bounds, rows)  # -inf where the row has no data
    if shapes is not None:
        excess = excess / shapes
    worst = np.argmax(excess, axis=1)
    return excess[np.arange(rows.shape[0]), worst], f[worst]


def calibrate(
    rows: np.ndarray,
    labels: Sequence[str],
    fit: FitFunction,
    frequency: np.ndarray,
    *,
    split: str,
    coverage: float | None,
    strict: bool = False,
    years: Sequence[int] | None = None,
    channel: str = "",
    key: str = "bound.coverage",
    shape: Callable[[np.ndarray], np.ndarray | None] | None = None,
    confidence: float = 0.95,
    dof: np.ndarray | None = None,
    tail: BoundTailSection | None = None,
    lag_window: np.ndarray | None = None,
    pad_factor: int = 4,
) -> Calibration:
    """Score every unit against the bound fitted without it and take the lift for ``coverage`` at ``confidence``.

    Parameters
    ----------
    rows : numpy.ndarray
        ``(n_units, n_frequency)`` envelopes, m2/Hz (``-inf``: no data there).
    labels : sequence of str
        The units' names.
    fit : callable
        ``envelope -> (model, sampled bound PSD)``: the run's own fit.
    frequency : numpy.ndarray
        Hz, of the columns.
    split : str
        What the units are (:data:`SPLITS`).
    coverage : float or None
        The level requested; None: scores only, no lift (the paper's bound).
    strict : bool
        Raise :class:`~tropobound.errors.ConfigError` when the level cannot be supported (always, from
        :data:`INTEGRITY_LEVEL`).
    years : sequence of int, optional
        The record year of each station-year unit.
    channel : str
        The IMU channel, for the record.
    key : str
        The configuration key named in warnings and errors.
    shape : callable, optional
        ``rows -> w(f) or None`` (:func:`spread_shape`): the lift's shape, computed for each unit from the
        others' rows and for the offered bound from all; None: the uniform lift.
    confidence : float
        ``bound.confidence``: of the tolerance statement (module :mod:`tropobound.tolerance`).
    dof : numpy.ndarray, optional
        The rows' estimates' degrees of freedom (same shape; ``inf`` where noise-free): the scores are then
        corrected for the estimation noise (:func:`~tropobound.tolerance.deconvolved_scores`). None: the rows
        are taken as they are (upper confidence limits, which carry their own noise).
    tail : BoundTailSection, optional
        ``bound.tail``; None: its defaults.
    lag_window, pad_factor : numpy.ndarray, int
        The Eq. 13 estimates' Langel window on lags ``0..K`` and their grid's padding: the bootstrap's noise is
        then correlated across frequency as theirs is, and each unit's bias is taken out with its spread
        (:func:`~tropobound.tolerance.score_noise`); None: independent noise, the spread only.
    """
    full_shape, shapes = _shapes(rows, shape)
    noise = _ScoreNoise(dof, confidence, lag_window, pad_factor)
    units, kappa, corrected = _held_out(rows, labels, fit, frequency, shapes, noise, split, years, channel)
    cal = lift_at(units, coverage, confidence=confidence, tail=tail, strict=strict, channel=channel, key=key)
    return dataclasses.replace(cal, shape=full_shape, kappa=kappa, corrected=corrected is not None)


@dataclasses.dataclass(frozen=True)
class _ScoreNoise:
    """What the scores' noise correction needs: :func:`calibrate`'s ``dof``, ``confidence`` and Eq. 13's window."""

    dof: np.ndarray | None
    confidence: float
    lag_window: np.ndarray | None
    pad_factor: int


def _held_out(
    rows: np.ndarray,
    labels: Sequence[str],
    fit: FitFunction,
    frequency: np.ndarray,
    shapes: np.ndarray | None,
    noise: _ScoreNoise,
    split: str,
    years: Sequence[int] | None,
    channel: str,
) -> tuple[list[HeldOutUnit], float, np.ndarray | None]:
    """Return the held-out units (each scored against the bound refitted without it), kappa and corrected scores."""
    n = rows.shape[0]
    if n < 2:
        return [], 1.0, None
    years = list(years) if years is not None else [-1] * n
    full, others = leave_one_out(rows)
    bounds = np.broadcast_to(fit(np.maximum(full, 0.0))[1], rows.shape).copy()
    for i, env in others.items():
        bounds[i] = fit(np.maximum(env, 0.0))[1]
    score, worst = _scores(rows, bounds, frequency, shapes)
    kappa, corrected = 1.0, None
    if noise.dof is not None:
        bias, var = score_noise(
            rows, bounds, noise.dof, shapes, lag_window=noise.lag_window, pad_factor=noise.pad_factor
        )
        corrected, kappa = deconvolved_scores(
            score, var, noise.confidence, bias if noise.lag_window is not None else None
        )
    units = [
        HeldOutUnit(
            split=split,
            unit=str(labels[i]),
            record_year=int(years[i]),
            score_db=float(score[i]),
            worst_frequency=float(worst[i]),
            sets_envelope=i in others,
            channel=channel,
            corrected_db=None if corrected is None else float(corrected[i]),
            **_refit_curves(i, frequency, rows, bounds, others),
        )
        for i in range(n)
    ]
    return units, kappa, corrected


def _refit_curves(i: int, frequency: np.ndarray, rows: np.ndarray, bounds: np.ndarray, others: dict) -> dict:
    """Return a unit's refit curves (:class:`HeldOutUnit`'s ``frequency, bound, held_out, training``), or none."""
    if i not in others:
        return {}
    return {"frequency": frequency, "bound": bounds[i], "held_out": rows[i], "training": others[i]}


def _shapes(rows: np.ndarray, shape) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Return the offered bound's lift shape (from all rows) and each unit's (the others'; 1 where none), or Nones."""
    full = shape(rows) if shape is not None and rows.shape[0] >= 2 else None
    if full is None:
        return None, None
    ones = np.ones(rows.shape[1])
    each = [shape(np.delete(rows, i, axis=0)) for i in range(rows.shape[0])]
    return full, np.stack([ones if w is None else w for w in each])


def covered(score_db: float | np.ndarray, applied_db: float) -> bool | np.ndarray:
    """Whether a (corrected) score lies under the applied lift: the one rule every count of covered units uses."""
    return np.asarray(score_db) <= applied_db + 1e-12


def lift_at(
    units: Sequence[HeldOutUnit],
    coverage: float | None,
    *,
    confidence: float,
    tail: BoundTailSection | None = None,
    strict: bool = False,
    channel: str = "",
    key: str = "bound.coverage",
) -> Calibration:
    """Return the lift for ``coverage`` at ``confidence`` from the units' scores, and the level it supports.

    Order statistics where they reach the level (:func:`~tropobound.tolerance.order_statistic_rank`), else a
    generalized Pareto tail when there are units enough for one, else the largest score with a warning (an
    error with ``strict`` or from :data:`INTEGRITY_LEVEL`) naming how many units the level needs. The scores
    are the units' :attr:`HeldOutUnit.calibration_db`; the same units at several levels give the price curve.
    The result's ``shape``, ``kappa`` and ``corrected`` are the defaults (:func:`calibrate` sets them).
    """
    tail = tail or BoundTailSection()
    n = len(units)
    units = list(units)
    scores = np.sort([u.calibration_db for u in units])
    where = f" ({channel})" if channel else ""
    base = {"units": units, "requested": coverage, "channel": channel, "confidence": float(confidence)}
    if n < 2:
        warning = (
            f"{key}{where}: {n} unit(s), nothing can be held out; the paper's bound is offered uncalibrated"
            if coverage
            else ""
        )
        return _checked(
            Calibration(**base, rank=0, quantile_db=0.0, applied_db=0.0, reached=0.0, reachable=0.0, warning=warning),
            strict,
            key,
        )
    reachable = coverage_at_confidence(n, n, confidence)
    method, rank, q, tail_fit_, warning = _set_lift(scores, coverage, confidence, tail, key, where, reachable)
    applied = max(0.0, q) if method != "none" else 0.0
    reached = coverage_at_confidence(int(np.sum(covered(scores, applied))), n, confidence)
    if method == "tail":
        reached = max(reached, float(coverage))
    cal = Calibration(
        **base,
        rank=rank,
        quantile_db=q,
        applied_db=applied,
        reached=reached,
        reachable=reachable,
        warning=warning,
        method=method,
        tail=tail_fit_,
    )
    return _checked(cal, strict, key)


def _set_lift(
    scores: np.ndarray,
    coverage: float | None,
    confidence: float,
    tail: BoundTailSection,
    key: str,
    where: str,
    reachable: float,
) -> tuple[str, int, float, TailFit | None, str]:
    """Return how the lift is set for ``coverage``, the rank, the score quantile, the tail fit and a warning.

    ``scores`` sorted; order statistics, else the tail, else the largest score (refused from
    :data:`INTEGRITY_LEVEL`).
    """
    n = len(scores)
    if not coverage:
        return "none", 0, float(scores[-1]), None, ""
    if (k := order_statistic_rank(n, coverage, confidence)) is not None:
        return "rank", k, float(scores[k - 1]), None, ""
    if n >= tail_min_units(tail):
        try:
            fitted = tail_fit(
                scores,
                1.0 - coverage,
                confidence,
                per_sqrt_n=tail.per_sqrt_n,
                min_exceedances=tail.min_exceedances,
                max_shape=tail.max_shape,
            )
        except ValueError as err:
            raise ConfigError(key, f"{key}{where} = {coverage:g} with {n} units: {err}") from err
        return "tail", 0, fitted.upper_db, fitted, ""
    need = min(units_needed(coverage, confidence), tail_min_units(tail))
    warning = (
        f"{key}{where} = {coverage:g} cannot be supported with {confidence:g} confidence by {n} units held out "
        f"(the largest of them supports {reachable:.3f}; {coverage:g} needs at least {need}: "
        f"{units_needed(coverage, confidence)} for order statistics, {tail_min_units(tail)} for a tail fit): "
        "the largest score is applied"
    )
    if coverage >= INTEGRITY_LEVEL:
        raise ConfigError(key, warning.replace("the largest score is applied", "an integrity level is refused"))
    return "largest", n, float(scores[-1]), None, warning


def _checked(cal: Calibration, strict: bool, key: str) -> Calibration:
    if strict and cal.warning:
        raise ConfigError(key.rsplit(".", 1)[0] + ".coverage_strict", cal.warning)
    return cal
