"""The workflow's own products that hold many stations: the PSD bundle of a batch and the station index.

A PSD job (rule ``psd_batch``) writes one netCDF4 file per batch of stations,
``psd/batches/{batch}.nc``, holding the station datasets of
:func:`tropobound.stages.spectra.batch_spectra` (segment PSDs, ACFs, valid
pairs per lag, per-segment metadata) as one table of the batch's segments: a
CF *indexed ragged array* (CF-1.8 section 9.3.4). Its dimensions are
``station``, ``segment`` (every segment of every station of the batch),
``frequency`` and ``lag``; ``station_index`` (on ``segment``, attribute
``instance_dimension = "station"``) names the station of each segment and
``segment_number`` its index within the station. A fleet of 10,000 stations
is then a few hundred files of a few dozen variables each, written and read
in one call, not 10,000 files or groups; :func:`read_station_psd` gives back
one station's dataset exactly as it was computed::

    from tropobound.io.products import read_station_psd
    read_station_psd("results/psd/batches/00002.nc", "S042")

``psd/stations.csv`` (rule ``fit_bound``) says which bundle holds each
station.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from tropobound.errors import InputError
from tropobound.io.cf import conform
from tropobound.io.files import atomic_output

__all__ = [
    "write_psd_bundle",
    "bundle_stations",
    "read_station_psd",
    "iter_psd_bundle",
    "PSDBundles",
    "bundle_path",
    "station_index",
]

#: The station dataset's scalar coordinates, one value per station in a bundle.
_STATION_COORDS = ("station", "lat", "lon", "height")


def _ragged(spectra: list[xr.Dataset], batch: str) -> xr.Dataset:
    """Return the batch's station datasets as one indexed ragged array over ``segment``."""
    first = spectra[0]
    per_seg = [k for k, v in first.data_vars.items() if v.dims[:1] == ("segment",)]
    counts = [ds.sizes["segment"] for ds in spectra]
    data = {k: (first[k].dims, np.concatenate([ds[k].values for ds in spectra]), first[k].attrs) for k in per_seg}
    data["station_index"] = (
        "segment",
        np.repeat(np.arange(len(spectra), dtype=np.int32), counts),
        {"long_name": "index of the segment's station", "instance_dimension": "station"},
    )
    data["segment_number"] = (
        "segment",
        np.concatenate([ds["segment"].values for ds in spectra]).astype(np.int32),
        first["segment"].attrs,
    )
    coords = {c: ("station", np.array([ds[c].values for ds in spectra]), first[c].attrs) for c in _STATION_COORDS}
    coords.update({c: first[c] for c in ("frequency", "lag", "unstable_frequency") if c in first.coords})
    return xr.Dataset(
        data,
        coords=coords,
        attrs={
            **{k: v for k, v in first.attrs.items() if k != "title"},
            "Conventions": "CF-1.8",
            "featureType": "timeSeries",
            "title": f"tropobound segment PSDs of batch {batch} ({len(spectra)} stations, indexed ragged array)",
            "batch": batch,
        },
    )


def _names(flat: xr.Dataset) -> list[str]:
    """Return the station ids of an (opened) bundle, in order."""
    return [str(s) for s in flat["station"].values]


def _station(flat: xr.Dataset, i: int) -> xr.Dataset:
    """Station ``i`` of an (opened) bundle as the station dataset of ``batch_spectra``."""
    rows = np.flatnonzero(flat["station_index"].values == i)
    ds = flat.drop_dims("station").isel(segment=rows)
    number = ds["segment_number"]
    ds = ds.drop_vars(["station_index", "segment_number"])
    ds = ds.assign_coords(segment=("segment", number.values, number.attrs))
    name = str(flat["station"].values[i])
    ds = ds.assign_coords({c: ((), flat[c].values[i], flat[c].attrs) for c in _STATION_COORDS})
    ds.attrs = {
        # the bundle file's own attributes (its batch, layout and history) are not the station's
        **{k: v for k, v in flat.attrs.items() if k not in ("batch", "featureType", "history")},
        "title": f"tropobound segment PSDs of station {name}",
    }
    return ds


def write_psd_bundle(spectra: list[xr.Dataset], path: str | os.PathLike, batch: str = "") -> None:
    """Write a batch's station datasets as one netCDF4 file (an indexed ragged array), atomically.

    Parameters
    ----------
    spectra : list of xarray.Dataset
        Station datasets of :func:`tropobound.stages.spectra.batch_spectra`,
        in batch order; they share ``frequency``, ``lag`` and attributes.
    path : path-like
    batch : str
        The batch label, kept as the attribute ``batch``.
    """
    with atomic_output(path, ".nc.tmp") as tmp:
        ds, encoding = conform(_ragged(spectra, batch))
        ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding)


def bundle_stations(path: str | os.PathLike) -> list[str]:
    """Return the stations of a bundle, in order."""
    with xr.open_dataset(path, engine="netcdf4") as flat:
        return _names(flat)


def read_station_psd(path: str | os.PathLike, station: str) -> xr.Dataset:
    """One station's dataset from a bundle (only its segments' rows are read)."""
    with xr.open_dataset(path, engine="netcdf4") as flat:
        names = _names(flat)
        if station not in names:
            raise InputError(path, f"no station {station!r} in this PSD bundle")
        return _station(flat, names.index(station)).load()


def iter_psd_bundle(path: str | os.PathLike) -> Iterator[xr.Dataset]:
    """Return the station datasets of a bundle, in order, from one reading of the file (memory: one bundle)."""
    flat = xr.load_dataset(path, engine="netcdf4")
    for i in range(flat.sizes["station"]):
        yield _station(flat, i)


class PSDBundles(Mapping):
    """Station id -> station dataset over a run's PSD bundles, read on access (memory: one station).

    Iterating, ``values()`` and ``items()`` walk the bundles in order, one
    bundle at a time, so a report over 10,000 stations never holds them all.
    """

    def __init__(self, bundles: list[str | os.PathLike]):
        self._where = {s: Path(b) for b in bundles for s in bundle_stations(b)}

    def __getitem__(self, station: str) -> xr.Dataset:
        """Read one station's PSD dataset from its bundle."""
        if station not in self._where:
            raise KeyError(station)
        return read_station_psd(self._where[station], station)

    def __iter__(self) -> Iterator[str]:
        """Iterate over the station ids, in order."""
        return iter(self._where)

    def __len__(self) -> int:
        """Return the number of stations."""
        return len(self._where)

    def items(self) -> Iterator[tuple[str, xr.Dataset]]:  # type: ignore[override]
        """(station, dataset) bundle by bundle: each file opened once (:func:`iter_psd_bundle`)."""
        for b in dict.fromkeys(self._where.values()):
            for ds in iter_psd_bundle(b):
                yield str(ds["station"].values), ds

    def values(self) -> Iterator[xr.Dataset]:  # type: ignore[override]
        """Iterate over the station datasets, bundle by bundle."""
        return (ds for _, ds in self.items())

    def subset(self, stations: list[str]) -> dict[str, xr.Dataset]:
        """Return these stations' datasets, each bundle holding some of them read once (memory: those stations)."""
        out = {}
        for b in dict.fromkeys(self._where[s] for s in stations):
            flat = xr.load_dataset(b, engine="netcdf4")
            names = _names(flat)
            out.update({s: _station(flat, names.index(s)) for s in stations if self._where[s] == b})
        return {s: out[s] for s in stations}


def bundle_path(segments_table: str | os.PathLike) -> Path:
    """Return the PSD bundle beside a batch's segment table: ``{batch}.segments.csv`` -> ``{batch}.nc``."""
    p = Path(segments_table)
    return p.with_name(p.name.split(".")[0] + ".nc")


def station_index(segment_tables: list[str | os.PathLike], tables: list[pd.DataFrame]) -> pd.DataFrame:
    """``station``, ``batch`` and ``file`` (the bundle) for every station of the batches' segment tables."""
    rows = [
        {"station": s, "batch": bundle_path(p).stem, "file": str(bundle_path(p))}
        for p, t in zip(segment_tables, tables)
        for s in dict.fromkeys(t["station"])
    ]
    return pd.DataFrame(rows, columns=["station", "batch", "file"])
