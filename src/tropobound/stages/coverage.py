"""Held-out coverage: how a bound fitted without some stations, years or recordings holds on them.

The fleet bound is exactly as tight as the data it was fitted on allow, so its
smallest margin over its own envelope is about 0 dB by construction. What a
filter designer needs is its margin over data it has not seen. This module
measures it by cross-validation:

- the fleet by station: the stations are dealt into ``K`` folds (a seeded
  permutation of the sorted ids, so a fold does not depend on the order of
  the input); each fold's bound is fitted, with the run's own bound settings,
  to the envelope of the other folds (Eq. 19) and compared with the envelope
  of the fold;
- the fleet by year, when the record spans more than one year: the record
  years are 365.25-day spans from the first epoch, a segment belongs to the
  one holding its mid-point, and each year is held out in turn;
- the IMU by recording: leave one recording out, compare with its upper
  confidence limits.

The margin of a fold is ``10 log10(bound / held-out envelope)`` per
frequency (dB); its *inflation needed* is ``max(0, -min margin)``: by how
much the bound's PSD must be raised for the fold to lie under it. The
envelope compared is what the fit takes (each segment's upper confidence
limit under ``psd.confidence``). For exchangeable stations, exactly one fold
holds the fleet's maximum at each frequency, so the fraction of (fold,
frequency) pairs whose held-out envelope exceeds its training envelope is
exactly ``1/K`` (:func:`held_out_fits` tests rely on this identity); the bound
lies above its training envelope, so its exceedance fraction is at most that.

``bound.inflation`` turns the evidence into the model offered: ``none`` (the
fitted bound), ``cross_validated`` (raised by the largest inflation any fold
needed) or a number of dB (:func:`inflation_db`).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
import xarray as xr

from tropobound.errors import ConfigError
from tropobound.noise.bound import margins_db
from tropobound.stages.fit import offered_fit

__all__ = [
    "RECORD_YEAR_S",
    "FoldCoverage",
    "record_years",
    "held_out_envelopes",
    "station_folds",
    "fold_envelopes",
    "held_out_fits",
    "fleet_coverage",
    "offered_bound_fit",
    "recording_coverage",
    "coverage_table",
    "coverage_record",
    "inflation_db",
]

#: Length of a record year, s (the year folds hold out 365.25-day spans from the record's first epoch).
RECORD_YEAR_S = 365.25 * 86400.0


@dataclass(frozen=True)
class FoldCoverage:
    """One held-out fold: what was left out, the bound fitted without it, and its margins.

    Attributes
    ----------
    split : str
        ``"station"``, ``"year"`` or ``"recording"``.
    fold : str
        The fold's label (its index, its record year, or the recording).
    n_held_out : int
        Stations (or segments' station-years, or recordings) held out.
    model : object
        The bound fitted without the fold (a :class:`~tropobound.noise.models.NoiseModel`).
    frequency, bound, held_out, training : numpy.ndarray
        Hz; the bound's sampled PSD, the fold's envelope and the other folds' envelope (m2/Hz).
    channel : str
        The IMU channel (``""`` for the fleet).
    """

    split: str
    fold: str
    n_held_out: int
    model: object
    frequency: np.ndarray
    bound: np.ndarray
    held_out: np.ndarray
    training: np.ndarray
    channel: str = ""
    grid: np.ndarray | None = None  # per frequency, "eq13" or "unstable" (the fleet's constraints)

    @property
    def margin_db(self) -> np.ndarray:
        """:func:`margins_db` of the bound over the held-out envelope, per frequency."""
        return margins_db(self.bound, self.held_out)

    @property
    def inflation_needed_db(self) -> float:
        """How far the bound's PSD must be raised (dB, >= 0) for the fold to lie under it."""
        m = self.margin_db
        return float(max(0.0, -np.min(m))) if m.size else 0.0


def record_years(start: np.ndarray, end: np.ndarray, t0: np.datetime64) -> np.ndarray:
    """The record year (0, 1, ...) of each segment: the 365.25-day span from ``t0`` holding its mid-point."""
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
        ``-inf`` where a station has no segment in a year.
    """
    f = spectra[0]["frequency"].values
    fu = spectra[0]["unstable_frequency"].values if "unstable_frequency" in spectra[0].coords else np.zeros(0)
    years_of = []
    for ds in spectra:
        keep = ds["in_envelope"].values.astype(bool)
        years_of.append(record_years(ds["segment_start"].values, ds["segment_end"].values, t0)[keep])
    years = np.unique(np.concatenate(years_of)) if years_of else np.zeros(0, np.int32)
    if years.size == 0:
        years = np.zeros(1, np.int32)
    env = np.full((len(spectra), years.size, f.size + fu.size), -np.inf)
    for i, (ds, yr) in enumerate(zip(spectra, years_of)):
        keep = ds["in_envelope"].values.astype(bool)
        if not keep.any():
            continue
        p = ds["psd_upper" if "psd_upper" in ds else "psd"].values[keep]
        if fu.size:
            u = ds["unstable_psd_upper"].values[keep]
            p = np.concatenate([p, np.where(np.isfinite(u), u, -np.inf)], axis=1)
        for j, y in enumerate(years):
            sel = yr == y
            if sel.any():
                env[i, j] = p[sel].max(axis=0)
    return xr.Dataset(
        {
            "held_out_envelope": (
                ("station", "record_year", "constraint"),
                env,
                {
                    "units": "m2 Hz-1",
                    "long_name": "envelope of the station's non-fault segments of the record year (as the fit takes)",
                },
            )
        },
        coords={
            "station": ("station", np.array([str(d["station"].values) for d in spectra], dtype=object)),
            "record_year": (
                "record_year",
                years.astype(np.int32),
                {"long_name": "365.25-day span from the record's first epoch holding the segment's mid-point"},
            ),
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
        },
        attrs={"record_start": str(np.datetime_as_string(t0, unit="s"))},
    )


def station_folds(stations: Iterable[str], k: int, seed: int) -> dict[str, int]:
    """Deal stations into ``min(k, n)`` folds: a permutation of the sorted ids (``numpy`` ``seed``), rank mod k."""
    ids = sorted({str(s) for s in stations})
    k = min(int(k), len(ids))
    order = np.random.default_rng(int(seed)).permutation(len(ids))
    return {ids[j]: int(r % k) for r, j in enumerate(order)} if k else {}


def fold_envelopes(
    summaries: Iterable[xr.Dataset], folds: dict[str, int]
) -> tuple[np.ndarray, np.ndarray, dict[int, np.ndarray], np.ndarray, dict[int, int]]:
    """Reduce the batches' :func:`held_out_envelopes`, one batch in memory at a time.

    Returns
    -------
    frequency : numpy.ndarray
    by_station : numpy.ndarray
        ``(k, n_frequency)``: each station fold's envelope (``-inf`` where empty).
    by_year : dict
        Record year -> its envelope over every station.
    counts : numpy.ndarray
        Stations per fold.
    year_counts : dict
        Record year -> stations with a segment in it.
    """
    k = max(folds.values()) + 1 if folds else 0
    f = by_station = None
    by_year: dict[int, np.ndarray] = {}
    counts = np.zeros(k, np.int64)
    year_counts: dict[int, int] = {}
    for sm in summaries:
        env = sm["held_out_envelope"].values
        if f is None:
            f = sm["constraint_frequency"].values
            by_station = np.full((k, f.size), -np.inf)
        station_env = env.max(axis=1)
        for i, s in enumerate(sm["station"].values):
            if str(s) not in folds:
                raise ValueError(f"station {s}: in a PSD batch but not in the fold assignment")
            j = folds[str(s)]
            by_station[j] = np.maximum(by_station[j], station_env[i])
            counts[j] += 1
        for j, y in enumerate(sm["record_year"].values):
            y = int(y)
            year_env = env[:, j].max(axis=0)
            by_year[y] = np.maximum(by_year[y], year_env) if y in by_year else year_env
            year_counts[y] = year_counts.get(y, 0) + int(np.any(env[:, j] > -np.inf, axis=1).sum())
    if f is None:
        raise ValueError("no PSD batch summary to take held-out envelopes from")
    by_year = {y: e for y, e in sorted(by_year.items()) if np.any(e > -np.inf)}
    return f, by_station, by_year, counts, year_counts


def _training(rows: np.ndarray, j: int) -> np.ndarray:
    others = np.delete(rows, j, axis=0)
    return others.max(axis=0) if others.size else np.full(rows.shape[1], -np.inf)


def held_out_fits(
    rows: np.ndarray,
    labels: Sequence[str],
    counts: Sequence[int],
    fit,
    frequency: np.ndarray,
    split: str,
    channel: str = "",
    grid: np.ndarray | None = None,
) -> list[FoldCoverage]:
    """For each row (a fold's envelope): fit ``fit(training envelope)`` on the other rows, keep the margins.

    Parameters
    ----------
    rows : numpy.ndarray
        ``(n_folds, n_frequency)`` envelopes, m2/Hz; ``-inf`` where a fold has no data.
    fit : callable
        ``envelope -> (model, sampled bound PSD)``: the run's own fit.

    A fold whose training envelope is empty (a single fold) is skipped.
    """
    out = []
    for j, (label, n) in enumerate(zip(labels, counts)):
        train = _training(rows, j)
        if not np.any(train > -np.inf) or not np.any(rows[j] > -np.inf):
            continue
        model, bound = fit(np.maximum(train, 0.0))
        out.append(FoldCoverage(split, str(label), int(n), model, frequency, bound, rows[j], train, channel, grid))
    return out


def coverage_table(folds: Sequence[FoldCoverage]) -> pd.DataFrame:
    """``coverage.csv``: per fold and frequency, the held-out and training envelopes, the bound, the margin."""
    parts = []
    for c in folds:
        parts.append(
            pd.DataFrame(
                {
                    "split": c.split,
                    "fold": c.fold,
                    **({"channel": c.channel} if c.channel else {}),
                    "frequency_hz": c.frequency,
                    **({"grid": c.grid} if c.grid is not None else {}),
                    "held_out_m2_hz": c.held_out,
                    "training_m2_hz": c.training,
                    "bound_m2_hz": c.bound,
                    "margin_db": c.margin_db,
                    "exceeds": c.margin_db < 0,
                }
            )
        )
    columns = [
        "split",
        "fold",
        "frequency_hz",
        "held_out_m2_hz",
        "training_m2_hz",
        "bound_m2_hz",
        "margin_db",
        "exceeds",
    ]
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=columns)


def _bands(f: np.ndarray, mask: np.ndarray) -> list[list[float]]:
    """The runs of ``mask`` as ``[f_first, f_last]`` ranges (Hz)."""
    idx = np.flatnonzero(mask)
    if not idx.size:
        return []
    cuts = np.flatnonzero(np.diff(idx) > 1)
    starts, ends = np.r_[idx[0], idx[cuts + 1]], np.r_[idx[cuts], idx[-1]]
    return [[float(f[a]), float(f[b])] for a, b in zip(starts, ends)]


def _fold_summary(c: FoldCoverage, describe) -> dict:
    m = c.margin_db
    finite = np.isfinite(m)
    j = int(np.argmin(m))
    exceed_train = c.held_out > c.training
    return {
        "split": c.split,
        "fold": c.fold,
        **({"channel": c.channel} if c.channel else {}),
        "n_held_out": c.n_held_out,
        "model": describe(c.model),
        "min_margin_db": float(m[j]),
        "min_margin_frequency_hz": float(c.frequency[j]),
        "median_margin_db": float(np.median(m[finite])) if finite.any() else None,
        "fraction_exceeding_bound": float(np.mean(m < 0)),
        "fraction_exceeding_training_envelope": float(np.mean(exceed_train)),
        "bands_exceeding_bound_hz": _bands(c.frequency, m < 0),
        "inflation_needed_db": c.inflation_needed_db,
    }


def coverage_record(folds: Sequence[FoldCoverage], describe, settings: dict) -> dict:
    """``coverage.json``: per fold its summary, and over all folds the distribution of held-out margins.

    ``describe`` turns a fold's model into a JSON record; ``settings`` are
    the folds' configuration, recorded as given.
    """
    rows = [_fold_summary(c, describe) for c in folds]
    all_m = np.concatenate([c.margin_db for c in folds]) if folds else np.zeros(0)
    all_m = all_m[np.isfinite(all_m)]
    q = [0.0, 0.01, 0.05, 0.25, 0.5, 0.75, 1.0]
    return {
        "settings": settings,
        "n_folds": len(folds),
        "splits": sorted({c.split for c in folds}),
        "inflation_needed_db": max((r["inflation_needed_db"] for r in rows), default=0.0),
        "folds_needing_inflation": int(sum(r["inflation_needed_db"] > 0 for r in rows)),
        "fraction_exceeding_bound": float(np.mean(all_m < 0)) if all_m.size else 0.0,
        "margin_quantiles_db": {f"{p:g}": float(np.quantile(all_m, p)) for p in q} if all_m.size else {},
        "folds": rows,
        "method": "fit the run's bound without the fold, compare it with the fold's envelope per frequency "
        "(what the fit takes: upper confidence limits under psd.confidence)",
    }


def inflation_db(setting: str | float | int | None, record: dict) -> float:
    """The inflation (dB) ``bound.inflation`` asks for: 0, the cross-validated one, or the number given.

    ``cross_validated`` on a fleet of one station (or one IMU recording) has
    no fold to measure: it gives 0 dB, and the model record says the
    evidence is missing (``n_folds`` 0).
    """
    if setting is None or setting == "none":
        return 0.0
    if setting == "cross_validated":  # with fewer than two stations (recordings) there is no fold: 0 dB
        return float(record["inflation_needed_db"]) if record.get("n_folds") else 0.0
    if isinstance(setting, bool) or not isinstance(setting, (int, float)):
        raise ConfigError("bound.inflation", f"must be none, cross_validated or a number of dB, not {setting!r}")
    if not np.isfinite(setting) or setting < 0:
        raise ConfigError("bound.inflation", f"must be a finite number of dB >= 0, not {setting!r}")
    return float(setting)


def offered_bound_fit(summary: xr.Dataset, dt: float, bound_cfg: dict, cache_dir: str | None = None):
    """The fit a held-out fold makes: ``envelope -> (model, sampled bound PSD)`` on the constraints of a
    batch summary (``constraint_frequency``, ``constraint_grid``), by the run's own rule for the offered
    kind (:func:`tropobound.stages.fit.offered_fit`: the composite where a FOGM is pinned by unstable
    segments). ``dt`` in s; ``bound_cfg`` the ``bound`` configuration.
    """
    f = summary["constraint_frequency"].values
    unstable_rows = summary["constraint_grid"].values.astype(str) == "unstable"

    def fit(envelope: np.ndarray):
        unstable = bool(np.any(envelope[unstable_rows] > 0))
        b = offered_fit(envelope, f, dt, bound_cfg, unstable, cache_dir or None)
        return b.model, b.model.sampled_psd(f, dt)

    return fit


def _summary(item: str | os.PathLike | xr.Dataset, lazy: bool = False):
    """A batch summary given in memory, or read from its file (``lazy``: opened, to read a few variables)."""
    if isinstance(item, xr.Dataset):
        return contextlib.nullcontext(item) if lazy else item
    return xr.open_dataset(item, engine="netcdf4") if lazy else xr.load_dataset(item, engine="netcdf4")


def fleet_coverage(summary_files: Sequence[str | os.PathLike | xr.Dataset], settings: dict, fit) -> list[FoldCoverage]:
    """The fleet's held-out folds from the PSD batches' summaries (by station; by year if the record has two).

    Parameters
    ----------
    summary_files : sequence of path-like or xarray.Dataset
        ``psd/batches/{batch}.summary.nc`` with :func:`held_out_envelopes` (or
        those datasets in memory); files are read twice, one at a time (the
        station ids, then the envelopes).
    settings : dict
        The ``coverage`` configuration: ``folds`` (K), ``seed``, ``by_year``.
    fit : callable
        ``envelope -> (model, sampled bound PSD)`` on the constraints
        (``constraint_frequency`` of the summaries).
    """
    stations, grid = [], None
    for p in summary_files:
        with _summary(p, lazy=True) as sm:
            stations += [str(s) for s in sm["station"].values]
            if grid is None:
                grid = sm["constraint_grid"].values.astype(str)
    folds = station_folds(stations, int(settings["folds"]), int(settings["seed"]))
    f, by_station, by_year, counts, year_counts = fold_envelopes(map(_summary, summary_files), folds)
    out = held_out_fits(by_station, [str(j) for j in range(len(counts))], counts, fit, f, "station", grid=grid)
    if settings.get("by_year", True) and len(by_year) > 1:
        years = list(by_year)
        n_in_year = [year_counts[y] for y in years]
        rows = np.stack([by_year[y] for y in years])
        out += held_out_fits(rows, [str(y) for y in years], n_in_year, fit, f, "year", grid=grid)
    return out


def recording_coverage(specs: Sequence[xr.Dataset], fit) -> list[FoldCoverage]:
    """Leave one IMU recording out, per channel: its upper confidence limits against the others' bound.

    ``specs`` are the recordings' spectra (``psd_upper`` on ``channel,
    frequency``), compared on the bins every recording has (as
    :func:`~tropobound.stages.imu.channel_envelope` takes them); ``fit`` is
    ``(envelope, frequency) -> (model, sampled bound PSD)``.
    """
    common = specs[0]["frequency"].values
    for s in specs[1:]:
        common = np.intersect1d(common, s["frequency"].values)
    names = [str(s.attrs["recording"]) for s in specs]
    stack = np.stack([s["psd_upper"].sel(frequency=common).values for s in specs])  # recording, channel, frequency
    out = []
    for i, c in enumerate(specs[0]["channel"].values):
        out += held_out_fits(
            stack[:, i, :], names, [1] * len(names), lambda e: fit(e, common), common, "recording", str(c)
        )
    return out
