"""The held-out units from the PSD batches' summaries, and the fleet's calibration run on them.

Stations or station-years (or an IMU's recordings), with their envelopes and degrees of freedom.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Sequence

import numpy as np
import xarray as xr

from tropobound.config_types import BoundSection, BoundTailSection
from tropobound.stages.coverage.calibration import Calibration, FitFunction, calibrate

__all__ = [
    "RECORD_YEAR_S",
    "record_years",
    "held_out_envelopes",
    "constraint_count",
    "envelopes_by",
    "constraint_coords",
    "unit_rows",
    "unit_rows_with_dof",
    "offered_bound_fit",
    "estimates_lag_window",
    "read_summary_variable",
    "fleet_coverage",
    "calibrate_fleet",
    "recording_coverage",
]


#: The spectra's attributes the held-out summaries keep: the estimates' window, for their noise's correlation.
WINDOW_ATTRS = ("sample_interval_s", "window_T1_s", "window_T2_s")


#: Length of a record year, s (the year units hold out 365.25-day spans from the record's first epoch).
RECORD_YEAR_S = 365.25 * 86400.0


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
    env, dof = envelopes_by(spectra, years_of, years)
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
        attrs={
            "record_start": str(np.datetime_as_string(t0, unit="s")),
            **{k: float(spectra[0].attrs[k]) for k in WINDOW_ATTRS if k in spectra[0].attrs},
        },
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
    spectra: Sequence[xr.Dataset], labels: Sequence[np.ndarray], values: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per station and label value, the envelope of its non-fault segments bearing that label, and its dof.

    ``labels[i]`` holds one label per *non-fault* segment of ``spectra[i]``
    (in order); returns ``(station, value, constraint)`` m2/Hz, ``-inf`` where
    a station has no segment with the label, and the degrees of freedom of the
    segment that sets each value (same shape; ``inf`` where no segment has the
    label or the constraint is taken as noise-free, :func:`_constraint_dof`).
    """
    shape = (len(spectra), len(values), constraint_count(spectra[0]))
    env, dof = np.full(shape, -np.inf), np.full(shape, np.inf)
    for i, (ds, lab) in enumerate(zip(spectra, labels)):
        keep = ds["in_envelope"].values.astype(bool)
        if not keep.any():
            continue
        p = _constraint_values(ds, keep)
        nu = _constraint_dof(ds, keep)
        cols = np.arange(p.shape[1])
        for j, v in enumerate(values):
            sel = np.asarray(lab) == v
            if sel.any():
                top = np.argmax(p[sel], axis=0)
                env[i, j] = p[sel][top, cols]
                dof[i, j] = nu[sel][top, cols]
    return env, dof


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


def offered_bound_fit(summary: xr.Dataset, dt: float, bound: BoundSection, cache_dir: str | None = None):
    """Return the fit each held-out unit's refit makes.

    ``envelope -> (model, sampled bound PSD)`` on the constraints of a batch summary (``constraint_frequency``,
    ``constraint_grid``), by the run's own rule for the offered kind (:func:`tropobound.stages.fit.offered_fit`: the
    composite where a FOGM is pinned by unstable segments). ``dt`` in s; ``bound`` the ``bound`` configuration.
    """
    from tropobound.stages.fit import offered_fit

    f = summary["constraint_frequency"].values
    unstable_rows = summary["constraint_grid"].values.astype(str) == "unstable"

    def fit(envelope: np.ndarray):
        unstable = bool(np.any(envelope[unstable_rows] > 0))
        b = offered_fit(envelope, f, dt, bound, unstable, cache_dir or None)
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
    tail: BoundTailSection | None = None,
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
    lag_window, pad = estimates_lag_window(parts[0])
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
        lag_window=lag_window,
        pad_factor=pad,
    )


def estimates_lag_window(summary: xr.Dataset) -> tuple[np.ndarray | None, int]:
    """Return the Eq. 13 estimates' Langel window on lags ``0..K`` and their grid's padding, from a held-out summary.

    ``(None, 4)`` where the summary does not carry the window (:data:`WINDOW_ATTRS`; an older summary): the
    bootstrap then draws independent noise per frequency.
    """
    from tropobound.spectral.psd import max_lag_samples
    from tropobound.spectral.window import langel

    if not all(k in summary.attrs for k in WINDOW_ATTRS):
        return None, 4
    dt, T1, T2 = (float(summary.attrs[k]) for k in WINDOW_ATTRS)
    K = max_lag_samples(T2, dt)
    n_eq13 = int(np.sum(summary["constraint_grid"].values.astype(str) == "eq13"))
    return langel(np.arange(K + 1) * dt, T1, T2), (n_eq13 - 1) // K


def calibrate_fleet(
    summaries: Sequence[str | os.PathLike | xr.Dataset],
    dt: float,
    bound: BoundSection,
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
    bound : BoundSection
        The ``bound`` configuration; its ``coverage`` and ``coverage_strict`` set the level.
    by_year : bool
        ``coverage.by_year``: hold out station-years rather than stations.
    cache_dir : str, optional
        :mod:`tropobound.cache` directory of the refits' linear programs.
    """
    first = summaries[0]
    in_memory = isinstance(first, xr.Dataset)
    with contextlib.nullcontext(first) if in_memory else xr.open_dataset(first, engine="netcdf4") as sm:
        fit = offered_bound_fit(sm, dt, bound, cache_dir)
    return fleet_coverage(
        summaries,
        fit,
        coverage=bound.coverage,
        by_year=by_year,
        strict=bound.coverage_strict,
        confidence=bound.confidence,
        tail=bound.tail,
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
