"""Each PSD batch's summary, written by its own job: station envelopes and curves for the report.

A report over 10,000 stations cannot reread every station's PSDs. So each
PSD job (rule ``psd_batch``) also writes ``psd/batches/{batch}.summary.nc``
(:func:`batch_summary`):
- per station, the envelope of its non-fault segment PSDs (the maximum per
  frequency, and which segment sets it), from which any bound's margin to the
  station follows (:func:`margins_from_summaries`);
- every non-fault segment PSD reduced to its maximum in 300 log-spaced
  frequency bins (:func:`~tropobound.spectral.envelope.log_bin_max`, never
  below the data): the grey lines of Figure 4 (:func:`segment_curves`).

The report then reads these small files one at a time
(:func:`read_summaries`: memory of one batch, whatever the fleet's size) and
the PSDs of the few stations it draws pages for, while the Kalman check runs.
Figure 4 draws at most :data:`MAX_CURVES` grey curves: beyond, a systematic
sample in fleet order (the envelope and the bound are always drawn whole).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pandas as pd
import xarray as xr

from tropobound.spectral.envelope import log_bin_max

__all__ = [
    "MARGIN_COLUMNS",
    "MAX_CURVES",
    "read_summaries",
    "station_margins_of",
    "segment_curves",
    "batch_summary",
    "margins_from_summaries",
    "curves_from_summaries",
]

MARGIN_COLUMNS = ["station", "min_margin_db", "at_hz", "segment"]

#: The most grey curves Figure 4 draws (memory and drawing time stay bounded at any fleet size).
MAX_CURVES = 2000


def station_margins_of(spectra: Iterable[xr.Dataset], f: np.ndarray, bound: np.ndarray) -> pd.DataFrame:
    """Per station: the smallest margin ``10 log10(bound / PSD)`` (dB) over its non-fault segments.

    ``+inf`` (segment -1) for a station whose segments are all faults.
    Closest to the bound first (ties in the order given).
    """
    rows = []
    for ds in spectra:
        s = str(ds["station"].values)
        keep = ds["in_envelope"].values.astype(bool)
        if not keep.any():
            rows.append({"station": s, "min_margin_db": np.inf, "at_hz": np.nan, "segment": -1})
            continue
        p = ds["psd"].values[keep]
        with np.errstate(divide="ignore", invalid="ignore"):
            m = np.where(p > 0, 10 * np.log10(bound[None, :] / p), np.inf)
        k, j = np.unravel_index(np.argmin(m), m.shape)
        rows.append(
            {
                "station": s,
                "min_margin_db": float(m[k, j]),
                "at_hz": float(f[j]),
                "segment": int(ds["segment"].values[keep][k]),
            }
        )
    table = pd.DataFrame(rows, columns=MARGIN_COLUMNS)
    return table.sort_values("min_margin_db", kind="stable").reset_index(drop=True)


def segment_curves(spectra: Iterable[xr.Dataset], f: np.ndarray, n_bins: int = 300) -> xr.Dataset:
    """Every non-fault segment PSD as its maximum per log-spaced frequency bin (float32, m2/Hz).

    Returns ``psd`` on ``(member, frequency)`` with ``station`` and
    ``segment`` on ``member``; the bins' centres are ``frequency`` (Hz).
    """
    curves, stations, segments = [], [], []
    fb = log_bin_max(f, np.zeros((1, f.size)), n_bins)[0]
    for ds in spectra:
        keep = ds["in_envelope"].values.astype(bool)
        if keep.any():
            fb, pb = log_bin_max(f, ds["psd"].values[keep], n_bins)
            curves.append(pb.astype(np.float32))
            stations += [str(ds["station"].values)] * int(keep.sum())
            segments += [int(v) for v in ds["segment"].values[keep]]
    psd = np.concatenate(curves) if curves else np.empty((0, fb.size), np.float32)
    return xr.Dataset(
        {
            "psd": (
                ("member", "frequency"),
                psd,
                {"units": "m2 Hz-1", "long_name": "segment PSD, maximum per log-spaced frequency bin"},
            )
        },
        coords={
            "frequency": ("frequency", fb, {"units": "Hz", "long_name": "geometric centre of the bin"}),
            "station": ("member", np.array(stations, dtype=object), {"long_name": "station id"}),
            "segment": ("member", np.array(segments, dtype=np.int32), {"long_name": "segment index"}),
        },
        attrs={"Conventions": "CF-1.8", "title": "tropobound segment PSDs reduced for Figure 4"},
    )


def batch_summary(spectra: list[xr.Dataset], n_bins: int = 300) -> xr.Dataset:
    """Return the report's summary of a PSD batch: per-station envelopes (and their segments) and Figure 4's curves.

    ``station_envelope`` (m2/Hz) on ``(station, frequency)``: the maximum of
    the station's non-fault segment PSDs, ``-inf`` for a station of faults
    only; ``station_envelope_segment`` the segment setting it (-1 there);
    ``curve`` on ``(member, bin)``: :func:`segment_curves`.
    """
    f = spectra[0]["frequency"].values
    env = np.full((len(spectra), f.size), -np.inf)
    seg = np.full((len(spectra), f.size), -1, np.int32)
    for i, ds in enumerate(spectra):
        keep = ds["in_envelope"].values.astype(bool)
        if keep.any():
            p = ds["psd"].values[keep]
            k = np.argmax(p, axis=0)
            env[i] = p[k, np.arange(f.size)]
            seg[i] = ds["segment"].values[keep][k]
    curves = segment_curves(spectra, f, n_bins).rename(frequency="bin", psd="curve")
    curves = curves.rename_vars(station="curve_station", segment="curve_segment")
    out = xr.Dataset(
        {
            "station_envelope": (
                ("station", "frequency"),
                env,
                {"units": "m2 Hz-1", "long_name": "maximum of the station's non-fault segment PSDs"},
            ),
            "station_envelope_segment": (
                ("station", "frequency"),
                seg,
                {"units": "1", "long_name": "segment setting the station envelope (-1: none)"},
            ),
        },
        coords={
            "station": ("station", np.array([str(d["station"].values) for d in spectra], dtype=object)),
            "frequency": ("frequency", f, {"units": "Hz", "long_name": "frequency"}),
        },
        attrs={"Conventions": "CF-1.8", "title": "tropobound report summary of a PSD batch"},
    )
    return xr.merge([out, curves.rename(bin="curve_frequency")], combine_attrs="override")


def margins_from_summaries(summaries: Iterable[xr.Dataset], bound: np.ndarray) -> pd.DataFrame:
    """:func:`station_margins_of` from the batches' summaries: one division per station, no PSD reread."""
    rows = []
    for sm in summaries:
        f = sm["frequency"].values
        env = sm["station_envelope"].values
        with np.errstate(divide="ignore", invalid="ignore"):
            m = np.where(env > 0, 10 * np.log10(bound[None, :] / env), np.inf)
        j = np.argmin(m, axis=1)
        for i, s in enumerate(sm["station"].values):
            mm = float(m[i, j[i]])
            rows.append(
                {
                    "station": str(s),
                    "min_margin_db": mm,
                    "at_hz": float(f[j[i]]) if np.isfinite(mm) else np.nan,
                    "segment": int(sm["station_envelope_segment"].values[i, j[i]]) if np.isfinite(mm) else -1,
                }
            )
    table = pd.DataFrame(rows, columns=MARGIN_COLUMNS)
    return table.sort_values("min_margin_db", kind="stable").reset_index(drop=True)


def curves_from_summaries(summaries: Iterable[xr.Dataset]) -> xr.Dataset:
    """Figure 4's curves of every batch, as :func:`segment_curves` returns them."""
    parts = list(summaries)
    return xr.Dataset(
        {
            "psd": (
                ("member", "frequency"),
                np.concatenate([sm["curve"].values for sm in parts]),
                parts[0]["curve"].attrs,
            )
        },
        coords={
            "frequency": ("frequency", parts[0]["curve_frequency"].values, {"units": "Hz", "long_name": "frequency"}),
            "station": ("member", np.concatenate([sm["curve_station"].values for sm in parts]).astype(object)),
            "segment": ("member", np.concatenate([sm["curve_segment"].values for sm in parts])),
        },
    )


def read_summaries(
    files: Iterable[str], bound: np.ndarray, max_curves: int = MAX_CURVES
) -> tuple[pd.DataFrame, xr.Dataset]:
    """Station margins and Figure 4's curves from the batches' summary files, one file in memory at a time.

    Parameters
    ----------
    files : iterable of path-like
        ``psd/batches/{batch}.summary.nc``, in fleet order.
    bound : numpy.ndarray
        The bound's sampled PSD on the summaries' frequencies, m2/Hz.
    max_curves : int
        Most curves kept: with ``M`` segments in all, every ``ceil(M / max_curves)``-th
        one in fleet order (attributes ``n_members`` and ``every`` say so).

    Returns
    -------
    margins : pandas.DataFrame
        :func:`margins_from_summaries` of every station.
    curves : xarray.Dataset
        :func:`curves_from_summaries` of the kept curves.
    """
    files = list(files)
    n = 0
    for f in files:
        with xr.open_dataset(f, engine="netcdf4") as sm:
            n += int(sm.sizes.get("member", 0))
    every = max(1, -(-n // max(int(max_curves), 1)))
    margins, parts, offset = [], [], 0
    for f in files:
        sm = xr.load_dataset(f, engine="netcdf4")
        margins.append(margins_from_summaries([sm], bound))
        k = int(sm.sizes.get("member", 0))
        keep = np.flatnonzero((offset + np.arange(k)) % every == 0)
        parts.append(sm[["curve", "curve_station", "curve_segment"]].isel(member=keep))
        offset += k
    table = pd.concat(margins, ignore_index=True).sort_values("min_margin_db", kind="stable")
    curves = curves_from_summaries(parts).assign_attrs(n_members=n, every=every)
    return table.reset_index(drop=True), curves
