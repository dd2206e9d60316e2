"""Max envelope of segment PSDs over all segments of all stations (paper, Eq. 19)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import xarray as xr

__all__ = ["envelope", "merge_envelopes", "log_bin_max"]


def _reduce(values: np.ndarray, station: np.ndarray, segment: np.ndarray, frequency: np.ndarray) -> xr.Dataset:
    # values, station, segment: (members, frequency)
    idx = np.argmax(values, axis=0)
    cols = np.arange(values.shape[1])
    return xr.Dataset(
        {
            "envelope": (
                "frequency",
                values[idx, cols],
                {
                    "units": "m2 Hz-1",
                    "long_name": "max envelope of segment PSDs (Eq. 19)",
                    "psd_convention": "two-sided",
                },
            ),
            "envelope_station": (
                "frequency",
                station[idx, cols].astype(str),
                {"long_name": "station whose segment sets the envelope"},
            ),
            "envelope_segment": (
                "frequency",
                segment[idx, cols].astype(np.int32),
                {"units": "1", "long_name": "segment (within its station) that sets the envelope"},
            ),
        },
        coords={"frequency": ("frequency", frequency, {"units": "Hz", "long_name": "frequency"})},
    )


def envelope(psd: xr.DataArray, dim: str = "member", allow_empty: bool = False) -> xr.Dataset:
    """Maximum over segments at each frequency, keeping who set it (Eq. 19).

    Parameters
    ----------
    psd : xarray.DataArray
        Segment PSDs, dims ``(dim, "frequency")``, two-sided, m^2/Hz, with
        coordinates ``station`` and ``segment`` along ``dim``.
    dim : str
        The dimension enumerating segments.
    allow_empty : bool
        Accept ``-inf`` rows (a placeholder for "no segment").

    Returns
    -------
    xarray.Dataset
        ``envelope`` (m^2/Hz), ``envelope_station`` and ``envelope_segment``
        on ``frequency``.
    """
    psd = psd.transpose(dim, "frequency")
    if psd.sizes[dim] == 0:
        raise ValueError("no segment PSD to take an envelope of")
    values = psd.values
    bad = np.isnan(values) | (np.isinf(values) & ~(allow_empty & (values < 0)))
    if bad.any():
        raise ValueError("segment PSDs contain NaN or inf")
    shape = values.shape
    station = np.broadcast_to(psd["station"].values[:, None], shape)
    segment = np.broadcast_to(psd["segment"].values[:, None], shape)
    out = _reduce(values, station, segment, psd["frequency"].values)
    out["envelope"].attrs["units"] = psd.attrs.get("units", "m2 Hz-1")
    return out


def merge_envelopes(parts: Sequence[xr.Dataset]) -> xr.Dataset:
    """Combine partial envelopes (e.g. one per batch of stations) into one.

    The maximum of maxima is the maximum, so a tree of partial envelopes
    gives exactly the fleet envelope of Eq. 19.
    """
    if not parts:
        raise ValueError("no partial envelope to merge")
    f = parts[0]["frequency"].values
    for p in parts[1:]:
        if p.sizes["frequency"] != f.size or not np.allclose(p["frequency"].values, f, rtol=1e-12, atol=0):
            raise ValueError("partial envelopes are on different frequency grids (different sample interval or T2?)")
    values = np.stack([p["envelope"].values for p in parts])
    station = np.stack([p["envelope_station"].values.astype(str) for p in parts])
    segment = np.stack([p["envelope_segment"].values for p in parts])
    out = _reduce(values, station, segment, f)
    out["envelope"].attrs["units"] = parts[0]["envelope"].attrs.get("units", "m2 Hz-1")
    return out


def log_bin_max(f: np.ndarray, p: np.ndarray, n: int = 300) -> tuple[np.ndarray, np.ndarray]:
    """Maximum of ``p`` (last axis) in ``n`` log-spaced frequency bins over ``f > 0`` (Hz).

    A lighter curve that is never below the data, so a plotted bound that
    clears it clears the data. Returns the bins' geometric centres (Hz) and
    the maxima (the units of ``p``); grids of at most ``n`` positive
    frequencies are returned as they are.
    """
    sel = f > 0
    f, p = f[sel], p[..., sel]
    if f.size <= n:
        return f, p
    edges = np.geomspace(f[0], f[-1] * (1 + 1e-12), n + 1)
    idx = np.clip(np.searchsorted(edges, f, side="right") - 1, 0, n - 1)
    keep = np.unique(idx)
    out = np.full(p.shape[:-1] + (keep.size,), -np.inf)
    for j, b in enumerate(keep):
        out[..., j] = p[..., idx == b].max(axis=-1)
    centre = np.sqrt(edges[keep] * edges[keep + 1])
    return centre, out
