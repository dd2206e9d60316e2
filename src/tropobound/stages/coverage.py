"""Calibrated coverage: the bound offered holds a stated probability, with a stated confidence, on units never seen.

The paper's bound (Eq. 19 on the Eq. 13 estimates, a FOGM above it) touches
its own envelope by construction; what a filter designer needs is how often
data it has *not* seen lie under it. ``bound.coverage = p`` with
``bound.confidence = c`` states that: **with confidence c for the units fitted,
a new station of the same population (or, when years are held out, a new year
of one of the fleet's stations) has a true PSD below the bound at every
frequency of the fit with probability at least p** ("true PSD": its PSD seen
through the Langel window, what its Eq. 13 estimate estimates).

It is reached in four steps:

1. Units are the fleet's stations, or its station-years when
   ``coverage.by_year`` is set and the record spans two record years
   (365.25-day spans from the first epoch; a segment belongs to the one
   holding its mid-point), or an IMU's recordings.
2. For each unit ``i`` the bound is refitted, with the run's own settings,
   to the envelope of all the other units, and its *score* is the smallest
   lift that puts the unit under it: ``s_i = max_f 10 log10(E_i(f) /
   B_{-i}(f))`` dB (negative: it lies under by that much). The envelope of
   the others is a maximum, so it differs from the fleet's only at the
   frequencies where unit ``i`` sets the fleet envelope: only those units
   need a refit, all others are scored against the fleet bound
   (:func:`leave_one_out`).
3. The scores are estimates: their spread holds the units' true differences
   and the sampling noise of their Eq. 13 estimates. The noise's share is
   measured by a parametric bootstrap of each unit's score with its
   estimates' degrees of freedom (``held_out_dof``) and taken out by variance
   matching (:func:`tropobound.tolerance.deconvolved_scores`), so that the
   *corrected* scores speak of true PSDs. Rows that are upper confidence
   limits (``psd.confidence`` > 0, the IMU) carry their noise already and are
   not corrected.
4. The lift is the corrected score that covers ``p`` with confidence ``c``:
   the ``k``-th smallest, Wilks's ``k`` (:func:`tropobound.tolerance.order_statistic_rank`)
   where the units suffice (59 for 0.95 at 0.95); beyond the order statistics,
   the upper confidence limit of the ``1 - p`` quantile of a generalized Pareto
   tail of the largest scores (:func:`tropobound.tolerance.tail_fit`), with at
   least 60 units; otherwise the largest score, with a warning naming how many
   units the level needs (an error with ``bound.coverage_strict``, and always
   from 0.99). The paper's bound is the floor: a negative lift never shrinks it.

**A lift shaped by the units' spread** (``imu.bound.lift: spread``, the IMU
default). The nested family need not be a uniform raise: with a fixed shape
``w(f)`` in ``(0, 1]`` the bound lifted by ``lambda`` is ``B(f) 10**(lambda
w(f) / 10)``, a unit's score is ``s_i = max_f 10 log10(E_i(f) / B_{-i}(f)) /
w_{-i}(f)`` (dB of lift where ``w = 1``), and the steps are unchanged (the
normalised scores of locally weighted conformal prediction: Papadopoulos et
al. 2008; Lei et al. 2018). :func:`spread_shape` takes ``w`` from how much the
units differ at each frequency, computed, like the bound, without the held-out
unit. ``w = 1`` everywhere is the uniform lift.

``coverage_reached`` is the coverage the applied lift supports with confidence
``c``: ``Beta(m, n - m + 1)``'s ``1 - c`` quantile for the ``m`` corrected
scores under it (the requested level where the tail set the lift).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import xarray as xr

from tropobound.errors import ConfigError
from tropobound.tolerance import (
    MAX_TAIL_SHARE,
    TailFit,
    coverage_at_confidence,
    deconvolved_scores,
    order_statistic_rank,
    percent,
    score_noise_variance,
    tail_fit,
    units_needed,
)

__all__ = [
    "RECORD_YEAR_S",
    "SPLITS",
    "HeldOutUnit",
    "Calibration",
    "record_years",
    "held_out_envelopes",
    "envelopes_by",
    "constraint_count",
    "constraint_coords",
    "unit_rows",
    "unit_rows_with_dof",
    "covered",
    "TailSettings",
    "METHODS",
    "INTEGRITY_LEVEL",
    "leave_one_out",
    "calibrate_fleet",
    "conformal_rank",
    "spread_shape",
    "calibrate",
    "read_summary_variable",
    "fleet_coverage",
    "offered_bound_fit",
    "recording_coverage",
    "coverage_table",
    "units_table",
    "coverage_record",
    "margin_db_setting",
]

#: Length of a record year, s (the year units hold out 365.25-day spans from the record's first epoch).
RECORD_YEAR_S = 365.25 * 86400.0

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
    true_score_db : float or None
        The score of the unit's true PSD as the calibration estimates it: the
        score with the estimation noise's share of the units' spread taken out
        (:func:`tropobound.tolerance.deconvolved_scores`), dB; None where the
        scores are not corrected (upper confidence limits, or no degrees of freedom).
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
    true_score_db: float | None = None

    @property
    def corrected_db(self) -> float:
        """The score with the estimation noise's share of the spread taken out (the score itself where none is)."""
        return self.score_db if self.true_score_db is None else self.true_score_db

    @property
    def margin_db(self) -> np.ndarray:
        """Margin of the refitted bound over the unit's envelope per frequency, dB (refitted units)."""
        from tropobound.noise.bound import margins_db

        return margins_db(self.bound, self.held_out)


@dataclass(frozen=True)
class TailSettings:
    """``bound.tail``: the generalized Pareto tail beyond the order statistics (:func:`~tropobound.tolerance.tail_fit`).

    Attributes
    ----------
    per_sqrt_n : float
        The tail is the ``per_sqrt_n sqrt(n)`` largest of ``n`` scores (at most a quarter of them).
    min_exceedances : int
        The fewest units above the threshold; four times it is the fewest units a tail fit takes.
    max_shape : float
        The GPD shape's upper bound (0: a tail in dB no heavier than exponential).
    """

    per_sqrt_n: float
    min_exceedances: int
    max_shape: float

    @classmethod
    def from_config(cls, section: dict | None = None) -> TailSettings:
        """Read ``bound.tail`` as the schema filled it; None: the schema's defaults (the one place they are written)."""
        if section is None:
            from tropobound.config import settings

            section = settings()["bound"]["tail"]
        return cls(**section)

    def keywords(self) -> dict:
        """Return the settings as :func:`~tropobound.tolerance.tail_fit` takes them."""
        return dataclasses.asdict(self)

    @property
    def min_units(self) -> int:
        """The fewest units a tail fit takes: ``min_exceedances`` over the largest share a tail may take."""
        return int(math.ceil(self.min_exceedances / MAX_TAIL_SHARE - 1e-9))


#: Levels from which a claim the units cannot support is an error whatever ``coverage_strict`` says: integrity levels.
INTEGRITY_LEVEL = 0.99

#: What the tail's confidence was measured on (docs/tail.md), said with every level set by the tail from 0.999 on.
TAIL_CAVEAT = (
    "the tail's confidence was checked by Monte Carlo on bounded and log-normal populations, where it holds; on a "
    "population with a heavy minority (a tenth of the stations with a Pareto factor) it held in only 55 to 88 % of "
    "fleets from 0.999 on, for want of the few units that show such a share (docs/tail.md)"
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


def record_years(start: np.ndarray, end: np.ndarray, t0: np.datetime64) -> np.ndarray:
    """Return the record year (0, 1, ...) of each segment: the 365.25-day span from ``t0`` holding its mid-point."""
    mid = (start - t0) / np.timedelta64(1, "s") + 0.5 * (end - start) / np.timedelta64(1, "s")
    return np.floor(np.asarray(mid, dtype=float) / RECORD_YEAR_S).astype(np.int32)


def held_out_envelopes(spectra: Sequence[xr.Dataset], t0: np.datetime64) -> xr.Dataset:
    """Per station and record year, the envelope of its non-fault segments of that year (what the fit takes).

    The quantity is the segments' ``psd_upper`` where the batch has it
    (``psd.confidence`` > 0), else ``psd``: the same as the fleet envelope's
    (:func:`~tropobound.stages.spectra.batch_envelope`), so the maximum over
    all stations and years of ``held_out_envelope`` is the fleet envelope.

    Unstable segments' periodogram limits (``unstable_psd_upper``, Section
    5.2), which the bound must also clear, follow on the same axis: the axis
    is the bound's constraints, ``constraint_frequency`` (Hz) with
    ``constraint_grid`` ``"eq13"`` or ``"unstable"``.

    Returns
    -------
    xarray.Dataset
        ``held_out_envelope`` (m2/Hz) on ``(station, record_year, constraint)``,
        ``-inf`` where a station has no segment in a year, and ``held_out_dof``:
        the degrees of freedom of the estimate that sets it (:func:`envelopes_by`).
    """
    years_of = []
    for ds in spectra:
        keep = ds["in_envelope"].values.astype(bool)
        years_of.append(record_years(ds["segment_start"].values, ds["segment_end"].values, t0)[keep])
    years = np.unique(np.concatenate(years_of)) if years_of else np.zeros(0, np.int32)
    if years.size == 0:
        years = np.zeros(1, np.int32)
    env, dof = envelopes_by(spectra, years_of, years, with_dof=True)
    return xr.Dataset(
        {
            "held_out_envelope": (
                ("station", "record_year", "constraint"),
                env,
                {
                    "units": "m2 Hz-1",
                    "long_name": "envelope of the station's non-fault segments of the record year (as the fit takes)",
                },
            ),
            "held_out_dof": (
                ("station", "record_year", "constraint"),
                dof,
                {
                    "units": "1",
                    "long_name": "equivalent degrees of freedom of the estimate setting held_out_envelope (inf: taken "
                    "as noise-free, the unstable periodogram bins and upper confidence limits)",
                },
            ),
        },
        coords={
            "station": ("station", np.array([str(d["station"].values) for d in spectra], dtype=object)),
            "record_year": (
                "record_year",
                years.astype(np.int32),
                {"long_name": "365.25-day span from the record's first epoch holding the segment's mid-point"},
            ),
            **constraint_coords(spectra[0]),
        },
        attrs={"record_start": str(np.datetime_as_string(t0, unit="s"))},
    )


def _constraint_values(ds: xr.Dataset, keep: np.ndarray) -> np.ndarray:
    """Return the kept segments' values on the bound's constraints.

    ``psd_upper`` (else ``psd``), then the unstable periodogram limits (``-inf`` where a segment has none).
    """
    p = ds["psd_upper" if "psd_upper" in ds else "psd"].values[keep]
    if "unstable_frequency" in ds.coords and ds.sizes["unstable_frequency"]:
        u = ds["unstable_psd_upper"].values[keep]
        p = np.concatenate([p, np.where(np.isfinite(u), u, -np.inf)], axis=1)
    return p


def constraint_count(ds: xr.Dataset) -> int:
    """Length of the ``constraint`` axis of a station's spectra: Eq. 13 frequencies and unstable bins."""
    return ds.sizes["frequency"] + (ds.sizes["unstable_frequency"] if "unstable_frequency" in ds.coords else 0)


def envelopes_by(
    spectra: Sequence[xr.Dataset], labels: Sequence[np.ndarray], values: np.ndarray, with_dof: bool = False
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Per station and label value, the envelope of its non-fault segments bearing that label.

    ``labels[i]`` holds one label per *non-fault* segment of ``spectra[i]``
    (in order); returns ``(station, value, constraint)`` m2/Hz, ``-inf`` where
    a station has no segment with the label. With ``with_dof``, also the degrees
    of freedom of the segment that sets each value (same shape; ``inf`` where
    no segment has the label or the constraint is taken as noise-free,
    :func:`_constraint_dof`).
    """
    shape = (len(spectra), len(values), constraint_count(spectra[0]))
    env, dof = np.full(shape, -np.inf), np.full(shape, np.inf)
    for i, (ds, lab) in enumerate(zip(spectra, labels)):
        keep = ds["in_envelope"].values.astype(bool)
        if not keep.any():
            continue
        p = _constraint_values(ds, keep)
        nu = _constraint_dof(ds, keep) if with_dof else None
        for j, v in enumerate(values):
            sel = np.asarray(lab) == v
            if sel.any():
                top = np.argmax(p[sel], axis=0)
                cols = np.arange(p.shape[1])
                env[i, j] = p[sel][top, cols]
                if nu is not None:
                    dof[i, j] = nu[sel][top, cols]
    return (env, dof) if with_dof else env


def _constraint_dof(ds: xr.Dataset, keep: np.ndarray) -> np.ndarray:
    """Return the kept segments' degrees of freedom on the constraints: Eq. 13's (halved at the ends), then inf.

    ``inf`` (taken as noise-free) for upper confidence limits (``psd.confidence`` > 0, which carry their own noise)
    and for the unstable periodogram bins (the correction then takes out less spread: the safe side).
    """
    from tropobound.spectral.confidence import segment_dof

    width = constraint_count(ds)
    if "psd_upper" in ds:
        return np.full((int(keep.sum()), width), np.inf)
    f = ds["frequency"].values
    attrs = ds.attrs
    _, per_f = segment_dof(
        ds["n_pairs"].values[keep],
        f,
        float(attrs["sample_interval_s"]),
        float(attrs["window_T1_s"]),
        float(attrs["window_T2_s"]),
    )
    return np.concatenate([per_f, np.full((per_f.shape[0], width - f.size), np.inf)], axis=1)


def constraint_coords(ds: xr.Dataset) -> dict:
    """Return the ``constraint`` axis's coordinates of a station's spectra: the Eq. 13 grid, then the unstable bins."""
    f = ds["frequency"].values
    fu = ds["unstable_frequency"].values if "unstable_frequency" in ds.coords else np.zeros(0)
    return {
        "constraint_frequency": (
            "constraint",
            np.concatenate([f, fu]),
            {"units": "Hz", "long_name": "frequency of the bound's constraint"},
        ),
        "constraint_grid": (
            "constraint",
            np.array(["eq13"] * f.size + ["unstable"] * fu.size, dtype=object),
            {"long_name": "eq13: the Eq. 13 grid; unstable: the unstable segments' periodogram bins"},
        ),
    }


def unit_rows(held_out: Sequence[xr.Dataset], by_year: bool) -> tuple[str, list[str], np.ndarray, np.ndarray]:
    """Each unit's envelope from :func:`held_out_envelopes` datasets (one batch each), stations or station-years.

    Station-years are the units when ``by_year`` and the record spans two
    record years (over all batches); a unit with no non-fault segment is left
    out (it constrains nothing).

    Returns
    -------
    split : str
        ``"station"`` or ``"station_year"``.
    labels : list of str
        The units' stations.
    years : numpy.ndarray
        Their record years (-1 for station units).
    rows : numpy.ndarray
        ``(n_units, n_constraints)`` envelopes, m2/Hz.
    """
    split, labels, years, rows, _ = unit_rows_with_dof(held_out, by_year)
    return split, labels, years, rows


def unit_rows_with_dof(
    held_out: Sequence[xr.Dataset], by_year: bool
) -> tuple[str, list[str], np.ndarray, np.ndarray, np.ndarray | None]:
    """:func:`unit_rows` and, where the summaries have ``held_out_dof``, each row's degrees of freedom (else None).

    A station unit's degrees of freedom at a constraint are those of its record year that sets its envelope there.
    """
    all_years = sorted({int(y) for h in held_out for y in h["record_year"].values if _has_data(h, int(y))})
    split = "station_year" if by_year and len(all_years) > 1 else "station"
    with_dof = all("held_out_dof" in h for h in held_out)
    labels, years, rows, dofs = [], [], [], []
    for h in held_out:
        env = h["held_out_envelope"].values
        nu = h["held_out_dof"].values if with_dof else np.full(env.shape, np.inf)
        for i, s in enumerate(h["station"].values):
            parts = [(int(y), env[i, j], nu[i, j]) for j, y in enumerate(h["record_year"].values)]
            if split == "station":
                top = np.argmax(env[i], axis=0)
                cols = np.arange(env.shape[-1])
                parts = [(-1, env[i][top, cols], nu[i][top, cols])]
            for y, e, d in parts:
                if np.any(e > -np.inf):
                    labels.append(str(s))
                    years.append(y)
                    rows.append(e)
                    dofs.append(d)
    width = held_out[0].sizes["constraint"] if held_out else 0
    stack = lambda a: np.stack(a) if a else np.zeros((0, width))  # noqa: E731
    return split, labels, np.asarray(years, np.int32), stack(rows), stack(dofs) if with_dof else None


def _has_data(h: xr.Dataset, year: int) -> bool:
    return bool(np.any(h["held_out_envelope"].sel(record_year=year).values > -np.inf))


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
    tail: TailSettings | None = None,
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
    tail : TailSettings, optional
        ``bound.tail``; None: its defaults.
    """
    n = rows.shape[0]
    years = list(years) if years is not None else [-1] * n
    full, others = leave_one_out(rows)
    units: list[HeldOutUnit] = []
    full_shape, shapes = _shapes(rows, shape)
    kappa, corrected = 1.0, None
    if n >= 2:
        _, full_bound = fit(np.maximum(full, 0.0))
        bounds = np.broadcast_to(full_bound, rows.shape).copy()
        for i, env in others.items():
            bounds[i] = fit(np.maximum(env, 0.0))[1]
        score, worst = _scores(rows, bounds, frequency, shapes)
        if dof is not None:
            noise = score_noise_variance(rows, bounds, dof, shapes)
            corrected, kappa = deconvolved_scores(score, noise, confidence)
        context = (split, labels, years, channel, frequency, rows, bounds, others)
        units = [_unit(i, context, score, worst, corrected) for i in range(n)]
    cal = _lift(units, coverage, strict, channel, key, confidence, tail or TailSettings.from_config())
    return dataclasses.replace(cal, shape=full_shape, kappa=kappa, corrected=corrected is not None)


def _unit(i: int, context: tuple, score: np.ndarray, worst: np.ndarray, corrected: np.ndarray | None) -> HeldOutUnit:
    """Return unit ``i``'s record: its score, where, and (for a unit that sets the envelope) its refit's curves."""
    split, labels, years, channel, frequency, rows, bounds, others = context
    refit = i in others
    detail = (frequency, bounds[i], rows[i], others[i]) if refit else (None, None, None, None)
    true = None if corrected is None else float(corrected[i])
    return HeldOutUnit(
        split, str(labels[i]), int(years[i]), float(score[i]), float(worst[i]), refit, channel, *detail, true
    )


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


def _lift(
    units: list[HeldOutUnit],
    coverage: float | None,
    strict: bool,
    channel: str,
    key: str,
    confidence: float,
    tail: TailSettings,
) -> Calibration:
    """Return the lift for ``coverage`` at ``confidence`` from the corrected scores, and the level it supports.

    Order statistics where they reach the level (:func:`~tropobound.tolerance.order_statistic_rank`), else a
    generalized Pareto tail when there are units enough for one, else the largest score with a warning (an
    error with ``strict`` or from :data:`INTEGRITY_LEVEL`) naming how many units the level needs.
    """
    n = len(units)
    scores = np.sort([u.corrected_db for u in units])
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
    rank, tail_fit_, warning = 0, None, ""
    if not coverage:
        method, q = "none", float(scores[-1])
    elif (k := order_statistic_rank(n, coverage, confidence)) is not None:
        method, rank, q = "rank", k, float(scores[k - 1])
    elif n >= tail.min_units:
        tail_fit_ = tail_fit(scores, 1.0 - coverage, confidence, **tail.keywords())
        method, q = "tail", tail_fit_.upper_db
    else:
        need = min(units_needed(coverage, confidence), tail.min_units)
        warning = (
            f"{key}{where} = {coverage:g} cannot be supported with {confidence:g} confidence by {n} units held out "
            f"(the largest of them supports {reachable:.3f}; {coverage:g} needs at least {need}: "
            f"{units_needed(coverage, confidence)} for order statistics, {tail.min_units} for a tail fit): "
            "the largest score is applied"
        )
        if coverage >= INTEGRITY_LEVEL:
            raise ConfigError(key, warning.replace("the largest score is applied", "an integrity level is refused"))
        method, rank, q = "largest", n, float(scores[-1])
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


def _checked(cal: Calibration, strict: bool, key: str) -> Calibration:
    if strict and cal.warning:
        raise ConfigError(key.rsplit(".", 1)[0] + ".coverage_strict", cal.warning)
    return cal


def offered_bound_fit(summary: xr.Dataset, dt: float, bound_cfg: dict, cache_dir: str | None = None):
    """Return the fit each held-out unit's refit makes.

    ``envelope -> (model, sampled bound PSD)`` on the constraints of a batch summary (``constraint_frequency``,
    ``constraint_grid``), by the run's own rule for the offered kind (:func:`tropobound.stages.fit.offered_fit`: the
    composite where a FOGM is pinned by unstable segments). ``dt`` in s; ``bound_cfg`` the ``bound`` configuration.
    """
    from tropobound.stages.fit import offered_fit

    f = summary["constraint_frequency"].values
    unstable_rows = summary["constraint_grid"].values.astype(str) == "unstable"

    def fit(envelope: np.ndarray):
        unstable = bool(np.any(envelope[unstable_rows] > 0))
        b = offered_fit(envelope, f, dt, bound_cfg, unstable, cache_dir or None)
        return b.model, b.model.sampled_psd(f, dt)

    return fit


def _summary(item: str | os.PathLike | xr.Dataset, lazy: bool = False):
    """Return a batch summary given in memory, or read from its file (``lazy``: opened, to read a few variables)."""
    if isinstance(item, xr.Dataset):
        return contextlib.nullcontext(item) if lazy else item
    return xr.open_dataset(item, engine="netcdf4") if lazy else xr.load_dataset(item, engine="netcdf4")


def read_summary_variable(
    items: Sequence[str | os.PathLike | xr.Dataset], var: str | Sequence[str]
) -> list[xr.Dataset]:
    """Read ``var`` (a name, or names of which those present), with its coordinates, from each PSD batch summary.

    One file open at a time; a summary is a file or a dataset in memory; its other variables are never read.
    """
    names = [var] if isinstance(var, str) else list(var)
    out = []
    for item in items:
        with _summary(item, lazy=True) as sm:
            out.append(sm[[v for v in names if v in sm or v == names[0]]].load())
    return out


def fleet_coverage(
    summary_files: Sequence[str | os.PathLike | xr.Dataset],
    fit: FitFunction,
    *,
    coverage: float | None,
    by_year: bool = True,
    strict: bool = False,
    confidence: float = 0.95,
    tail: TailSettings | None = None,
) -> Calibration:
    """Return the fleet's calibration from the PSD batches' summaries (stations, or station-years; module docstring).

    Parameters
    ----------
    summary_files : sequence of path-like or xarray.Dataset
        ``psd/batches/{batch}.summary.nc`` with :func:`held_out_envelopes`
        (or those datasets in memory), read one at a time.
    fit : callable
        ``envelope -> (model, sampled bound PSD)`` on the constraints
        (``constraint_frequency`` of the summaries).
    coverage, by_year, strict, confidence, tail
        ``bound.coverage``, ``coverage.by_year``, ``bound.coverage_strict``, ``bound.confidence``, ``bound.tail``.
    """
    parts = read_summary_variable(summary_files, ["held_out_envelope", "held_out_dof"])
    if not parts:
        raise ValueError("no PSD batch summary to take held-out envelopes from")
    f = parts[0]["constraint_frequency"].values
    split, labels, years, rows, dof = unit_rows_with_dof(parts, by_year)
    return calibrate(
        rows,
        labels,
        fit,
        f,
        split=split,
        coverage=coverage,
        strict=strict,
        years=years,
        confidence=confidence,
        dof=dof,
        tail=tail,
    )


def calibrate_fleet(
    summaries: Sequence[str | os.PathLike | xr.Dataset],
    dt: float,
    bound_cfg: dict,
    *,
    by_year: bool = True,
    cache_dir: str | None = None,
) -> Calibration:
    """Return the calibration of the fleet bound: the offered fit (:func:`offered_bound_fit`) on each held-out unit.

    The one order the library (:func:`tropobound.api.fit_bound`) and the
    workflow (rule ``fit_bound``) both follow: the refit's constraints from the
    first summary, then :func:`fleet_coverage` over all of them.

    Parameters
    ----------
    summaries : sequence of path-like or xarray.Dataset
        The PSD batches' summaries (:func:`held_out_envelopes`), files or datasets.
    dt : float
        Sample interval, s.
    bound_cfg : dict
        The ``bound`` configuration; its ``coverage`` and ``coverage_strict`` set the level.
    by_year : bool
        ``coverage.by_year``: hold out station-years rather than stations.
    cache_dir : str, optional
        :mod:`tropobound.cache` directory of the refits' linear programs.
    """
    first = summaries[0]
    in_memory = isinstance(first, xr.Dataset)
    with contextlib.nullcontext(first) if in_memory else xr.open_dataset(first, engine="netcdf4") as sm:
        fit = offered_bound_fit(sm, dt, bound_cfg, cache_dir)
    return fleet_coverage(
        summaries,
        fit,
        coverage=bound_cfg["coverage"],
        by_year=by_year,
        strict=bool(bound_cfg["coverage_strict"]),
        confidence=float(bound_cfg["confidence"]),
        tail=TailSettings.from_config(bound_cfg["tail"]),
    )


def recording_coverage(
    specs: Sequence[xr.Dataset], fit, *, coverage: float | None, strict: bool = False, shape=None, confidence: float
) -> dict[str, Calibration]:
    """Per IMU channel, the calibration over recordings (each one's upper confidence limits, as the fit takes).

    ``specs`` are the recordings' spectra (``psd_upper`` on ``channel,
    frequency``), compared on the bins every recording has (as
    :func:`~tropobound.stages.imu.channel_envelope` takes them); ``fit`` is
    ``(envelope, frequency, channel) -> (model, sampled bound PSD)``; ``shape`` and ``confidence`` as
    :func:`calibrate` takes them. The rows are upper confidence limits, so the scores are not corrected.
    """
    common = specs[0]["frequency"].values
    for s in specs[1:]:
        common = np.intersect1d(common, s["frequency"].values)
    names = [str(s.attrs["recording"]) for s in specs]
    stack = np.stack([s["psd_upper"].sel(frequency=common).values for s in specs])  # recording, channel, frequency
    return {
        str(c): calibrate(
            stack[:, i, :],
            names,
            lambda e, c=str(c): fit(e, common, c),
            common,
            split="recording",
            coverage=coverage,
            strict=strict,
            channel=str(c),
            key="imu.bound.coverage",
            shape=shape,
            confidence=confidence,
        )
        for i, c in enumerate(specs[0]["channel"].values)
    }


def coverage_table(cals: Sequence[Calibration]) -> pd.DataFrame:
    """``coverage.csv``: per frequency, each envelope-setting unit against the bound refitted without it."""
    parts = []
    for cal in cals:
        for u in cal.units:
            if not u.sets_envelope:
                continue
            parts.append(
                pd.DataFrame(
                    {
                        "split": u.split,
                        "unit": u.unit,
                        "record_year": u.record_year,
                        **({"channel": u.channel} if u.channel else {}),
                        "frequency_hz": u.frequency,
                        "held_out_m2_hz": u.held_out,
                        "training_m2_hz": u.training,
                        "bound_m2_hz": u.bound,
                        "margin_db": u.margin_db,
                        "exceeds": u.margin_db < 0,
                    }
                )
            )
    columns = ["split", "unit", "record_year", "frequency_hz", "held_out_m2_hz", "training_m2_hz", "bound_m2_hz"]
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=columns + ["margin_db", "exceeds"])


def units_table(cals: Sequence[Calibration]) -> pd.DataFrame:
    """``coverage_units.csv``: every held-out unit's score, whether it sets the envelope, whether it is covered."""
    rows = [
        {
            "split": u.split,
            "unit": u.unit,
            "record_year": u.record_year,
            **({"channel": u.channel} if u.channel else {}),
            "score_db": u.score_db,
            "worst_frequency_hz": u.worst_frequency,
            "sets_envelope": u.sets_envelope,
            "true_score_db": u.corrected_db,
            "covered": bool(covered(u.corrected_db, cal.applied_db)),
        }
        for cal in cals
        for u in cal.units
    ]
    columns = ["split", "unit", "record_year", "score_db", "worst_frequency_hz", "sets_envelope", "true_score_db"]
    columns += ["covered"]
    return pd.DataFrame(rows, columns=None if rows else columns).sort_values("score_db", ascending=False)


def _unit_summary(u: HeldOutUnit) -> dict:
    m = u.margin_db
    finite = np.isfinite(m)
    return {
        "split": u.split,
        "unit": u.unit,
        "record_year": u.record_year,
        **({"channel": u.channel} if u.channel else {}),
        "score_db": u.score_db,
        "worst_frequency_hz": u.worst_frequency,
        "median_margin_db": float(np.median(m[finite])) if finite.any() else None,
        "fraction_exceeding_bound": float(np.mean(m < 0)),
    }


def coverage_record(cal: Calibration) -> dict:
    """``coverage.json``: the coverage statement, the calibration's numbers, and the envelope-setting units."""
    scores = np.array([u.corrected_db for u in cal.units])
    q = [0.0, 0.5, 0.9, 0.95, 0.99, 1.0]
    return {
        "statement": cal.statement(),
        "coverage_requested": cal.requested,
        "coverage_reached": cal.reached,
        "exceedance": cal.exceedance,
        "confidence": cal.confidence,
        "about": "true PSD" if cal.corrected else "estimated PSD",
        "coverage_reachable": cal.reachable,
        "coverage_method": cal.method,
        "coverage_method_means": METHODS[cal.method],
        "n_units": cal.n_units,
        "held_out": cal.split,
        "held_out_means": SPLITS[cal.split],
        "rank": cal.rank,
        "quantile_db": cal.quantile_db,
        "applied_db": cal.applied_db,
        "noise_kept_kappa": cal.kappa,
        "tail": cal.tail.record() if cal.tail is not None else None,
        "lift_shape": "uniform" if cal.shape is None else "spread",
        "warning": cal.warning,
        "caveat": cal.caveat,
        "units_setting_envelope": int(sum(u.sets_envelope for u in cal.units)),
        "units_covered": int(np.sum(covered(scores, cal.applied_db))) if scores.size else 0,
        "score_quantiles_db": {f"{p:g}": float(np.quantile(scores, p)) for p in q} if scores.size else {},
        "corrected_scores_db": [float(v) for v in np.sort(scores)],
        "setting_units": [_unit_summary(u) for u in cal.units if u.sets_envelope],
        "method": "leave one unit out: refit the run's bound without it, score = the largest excess (dB) of its "
        "envelope over that bound"
        + ("" if cal.shape is None else " over the lift's shape (the spread of the others' envelopes)")
        + (
            "; the estimation noise's share of the scores' spread taken out (parametric bootstrap of each unit's "
            "score with its degrees of freedom, variance matching)"
            if cal.corrected
            else ""
        )
        + f"; lift = {METHODS[cal.method]}, at {cal.confidence:g} confidence, floored at 0 dB",
    }


def margin_db_setting(value: float | int | None, key: str = "bound.margin_db") -> float:
    """Return a fixed margin (dB, >= 0) stacked on the calibrated bound; None is 0."""
    if value is None:
        return 0.0
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
        raise ConfigError(key, f"must be a finite number of dB >= 0, not {value!r}")
    return float(value)
