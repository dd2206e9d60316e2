"""The workflow's own products that hold many stations: the PSD bundle of a batch and the station index.

A PSD job (rule ``psd_batch``) writes one netCDF4 file per batch of stations,
``psd/batches/{batch}.nc``, with one group per station holding exactly the
station dataset of :func:`tropobound.stages.spectra.batch_spectra` (segment
PSDs, ACFs, valid pairs per lag, per-segment metadata). A fleet of 10,000
stations is then 10,000 groups in a few hundred files, not 10,000 files, and
a reader opens one station without reading the others::

    xr.open_dataset("results/psd/batches/00002.nc", group="S042")

``psd/stations.csv`` (rule ``fit_bound``) says which bundle holds each
station.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from pathlib import Path

import pandas as pd
import xarray as xr

from tropobound.errors import InputError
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


def write_psd_bundle(spectra: list[xr.Dataset], path: str | os.PathLike, batch: str = "") -> None:
    """Write a batch's station datasets as one netCDF4 file, one group per station, atomically.

    The root group carries the batch label, its stations (in order) and the
    attributes the station datasets share.
    """
    stations = [str(ds["station"].values) for ds in spectra]
    root = xr.Dataset(
        attrs={
            **{k: v for k, v in spectra[0].attrs.items() if k != "title"},
            "Conventions": "CF-1.8",
            "title": f"tropobound segment PSDs of batch {batch} ({len(stations)} stations, one group each)",
            "batch": batch,
            "stations": " ".join(stations),
        }
    )
    tree = xr.DataTree.from_dict({"/": root, **{f"/{s}": ds for s, ds in zip(stations, spectra)}})
    with atomic_output(path, ".nc.tmp") as tmp:
        tree.to_netcdf(tmp, engine="netcdf4")


def bundle_stations(path: str | os.PathLike) -> list[str]:
    """The stations of a bundle, in order (from its root attributes)."""
    with xr.open_dataset(path, engine="netcdf4") as root:
        return str(root.attrs.get("stations", "")).split()


def read_station_psd(path: str | os.PathLike, station: str) -> xr.Dataset:
    """One station's dataset from a bundle (only its group is read)."""
    if station not in bundle_stations(path):
        raise InputError(path, f"no group for station {station!r} in this PSD bundle")
    return xr.load_dataset(path, group=station, engine="netcdf4")


def iter_psd_bundle(path: str | os.PathLike) -> Iterator[xr.Dataset]:
    """The station datasets of a bundle, in order, from one opening of the file (memory: one bundle)."""
    with xr.open_datatree(path, engine="netcdf4") as tree:
        tree = tree.load()
    for s in bundle_stations(path):
        yield tree[s].to_dataset()


class PSDBundles(Mapping):
    """Station id -> station dataset over a run's PSD bundles, read on access (memory: one station).

    Iterating, ``values()`` and ``items()`` walk the bundles in order, one
    group at a time, so a report over 10,000 stations never holds them all.
    """

    def __init__(self, bundles: list[str | os.PathLike]):
        self._where = {s: Path(b) for b in bundles for s in bundle_stations(b)}

    def __getitem__(self, station: str) -> xr.Dataset:
        if station not in self._where:
            raise KeyError(station)
        return xr.load_dataset(self._where[station], group=station, engine="netcdf4")

    def __iter__(self) -> Iterator[str]:
        return iter(self._where)

    def __len__(self) -> int:
        return len(self._where)

    def items(self) -> Iterator[tuple[str, xr.Dataset]]:  # type: ignore[override]
        """(station, dataset) bundle by bundle: each file opened once (:func:`iter_psd_bundle`)."""
        for b in dict.fromkeys(self._where.values()):
            for ds in iter_psd_bundle(b):
                yield str(ds["station"].values), ds

    def values(self) -> Iterator[xr.Dataset]:  # type: ignore[override]
        return (ds for _, ds in self.items())

    def subset(self, stations: list[str]) -> dict[str, xr.Dataset]:
        """These stations' datasets, each bundle holding some of them opened once (memory: those stations)."""
        want = set(stations)
        out = {}
        for b in dict.fromkeys(self._where[s] for s in stations):
            for ds in iter_psd_bundle(b):
                s = str(ds["station"].values)
                if s in want:
                    out[s] = ds
        return {s: out[s] for s in stations}


def bundle_path(segments_table: str | os.PathLike) -> Path:
    """The PSD bundle beside a batch's segment table: ``{batch}.segments.csv`` -> ``{batch}.nc``."""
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
