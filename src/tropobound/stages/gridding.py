"""Measured delays onto the fleet's grid, scattered over jobs: parse, plan, grid.

The three steps of reading zenith total delays (rules ``ztd_parse``, ``ztd_plan``, ``ztd_grid``):

1. :func:`parse_group`: one group of files (:func:`tropobound.plan.ztd_file_groups`) read by their own
   readers into rows (``station``, ``time``, ``ztd_mm``, each row's file centre and file number, the
   meteorology of SuomiNet files) and a summary (stations, span, stated sampling, the coordinates the
   files give), streamed to Parquet and JSON (:func:`parse_files` holds them in memory instead).
2. :func:`plan_grid`: from every group's summary, the fleet's grid (step, offset, first and last year)
   and each station's coordinates, with the checks that need the whole network (one kind of input,
   one sampling, coordinates for every station, no site-code clash).
3. :func:`grid_batch`: one batch of stations, its rows read from the groups that hold them (Parquet
   row groups by station), duplicates across files resolved
   (:func:`tropobound.io.sinex.resolve_duplicates`), screened and put on the grid
   (:func:`tropobound.io.ztd.grid_fleet`), a few stations at a time.

No job holds more than one file of its group, or its batch. The one-process readers (:func:`network_fleet`,
:func:`suominet_fleet`, :func:`read_ztd_files`) are the same three steps on one group and one batch.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from tropobound.errors import InputError
from tropobound.io.files import atomic_output, write_text
from tropobound.io.networks import read_station_coordinates
from tropobound.io.sinex import resolve_duplicates
from tropobound.io.ztd import grid_fleet, is_plt, product_rows, read_plt

__all__ = [
    "GridPlan",
    "parse_files",
    "parse_group",
    "read_summary",
    "parsed_loader",
    "plan_grid",
    "grid_batch",
    "fleet_coordinates",
    "chunk_size",
    "chunk_starts",
    "suominet_fleet",
    "network_fleet",
    "read_ztd_files",
]

#: Station-years gridded at once inside a batch: bounds a job's rows in memory (32 station-years of 5-minute
#: rows are about 3.4 million, 100 MB).
CHUNK_STATION_YEARS = 32
#: Rows per Parquet row group: a batch's read skips the groups of other stations by their statistics.
ROW_GROUP = 1 << 15
SUOMINET_SOURCE = "SuomiNet (UCAR) .plt files"
PRODUCTS_SOURCE = "network troposphere products"
_SITE_COLUMNS = ["lat_deg", "lon_deg", "height_m", "site_code", "name"]


def _read_file(path: Path, number: int) -> tuple[pd.DataFrame, pd.DataFrame, float | None, str]:
    """Read one file's rows, the coordinates it gives, its stated sampling (s) and its kind.

    The rows are sorted by station and epoch, with ``file_no``.
    """
    if is_plt(path):
        rows = read_plt(path)
        rows, coords, sampling, kind = rows.assign(station=rows.attrs["site"]), pd.DataFrame(), None, "suominet"
    else:
        rows, coords, sampling = product_rows(path)
        kind = "products"
    keep = ["station", "time", "ztd_mm"] + [c for c in ("centre", "pressure_hpa", "temp_c", "rh_pct") if c in rows]
    ids = rows["station"].astype("category")
    ids = ids.cat.reorder_categories(sorted(ids.cat.categories))  # sorts as the ids do
    rows = rows[keep].assign(station=ids, file_no=np.int32(number))
    return rows.sort_values(["station", "time"], kind="stable", ignore_index=True), coords, sampling, kind


def _spacing(rows: pd.DataFrame) -> float | None:
    """Median spacing of each station's distinct epochs, s (None with fewer than two)."""
    t = rows[["station", "time"]].drop_duplicates().sort_values(["station", "time"])
    code = pd.Categorical(t["station"]).codes
    same = code[1:] == code[:-1]
    d = np.diff(t["time"].to_numpy())[same] / np.timedelta64(1, "s")
    return float(np.median(d)) if d.size else None


class _Summary:
    """What a group's files say, gathered file by file (:func:`parse_files`)."""

    def __init__(self, paths: Sequence[str | os.PathLike]):
        self.files = [str(p) for p in paths]
        self.sites: list[pd.DataFrame] = []
        self.stated: set[float] = set()
        self.kinds: set[str] = set()
        self.stations: set[str] = set()
        self.spacings: list[float] = []
        self.n_rows, self.t_min, self.t_max = 0, None, None

    def add(self, rows: pd.DataFrame, coords: pd.DataFrame, sampling: float | None, kind: str) -> None:
        if len(coords):
            self.sites.append(coords.reindex(columns=_SITE_COLUMNS).rename_axis("station").reset_index())
        self.stated |= {sampling} if sampling else set()
        self.kinds.add(kind)
        if len(self.kinds) > 1:
            raise InputError(self.files[0], "SuomiNet files and network products in one run: give one kind")
        self.stations.update(str(s) for s in rows["station"].unique())
        if not self.stated and (sp := _spacing(rows)) is not None:
            self.spacings.append(sp)
        self.n_rows += len(rows)
        if len(rows):
            t = rows["time"].to_numpy()
            lo, hi = t.min(), t.max()
            self.t_min = lo if self.t_min is None else min(lo, self.t_min)
            self.t_max = hi if self.t_max is None else max(hi, self.t_max)

    def record(self) -> dict:
        sites = (
            pd.concat(self.sites, ignore_index=True)
            if self.sites
            else pd.DataFrame(columns=["station", *_SITE_COLUMNS])
        )
        return {
            "kind": next(iter(self.kinds), "products"),
            "files": self.files,
            "stations": sorted(self.stations),
            "n_rows": self.n_rows,
            "t_min": None if self.t_min is None else str(self.t_min),
            "t_max": None if self.t_max is None else str(self.t_max),
            "sampling_s": sorted(self.stated),
            "spacing_s": None if self.stated or not self.spacings else float(np.median(self.spacings)),
            "sites": json.loads(sites.to_json(orient="records")),
        }


def parse_files(paths: Sequence[str | os.PathLike], file_numbers: Sequence[int]) -> tuple[pd.DataFrame, dict]:
    """Read one group of files (one kind) into rows and a summary, in memory (:func:`parse_group` streams them).

    Parameters
    ----------
    paths : sequence of path-like
    file_numbers : sequence of int
        Each file's place in the run's sorted list of files: the rank by which duplicates across files
        are resolved when their centres tie.

    Returns
    -------
    rows : pandas.DataFrame
        ``station`` (categorical), ``time``, ``ztd_mm``, ``centre`` (products) or ``pressure_hpa``,
        ``temp_c``, ``rh_pct`` (SuomiNet), ``file_no``; sorted by station and time.
    summary : dict
        ``kind``, ``files``, ``stations``, ``n_rows``, ``t_min``, ``t_max`` (ISO), ``sampling_s`` (the
        intervals the files state), ``spacing_s`` (median epoch spacing), ``sites`` (coordinates given
        by the files: ``station``, ``lat_deg``, ``lon_deg``, ``height_m``, ``site_code``, ``name``).
    """
    summary, parts = _Summary(paths), []
    for path, no in zip(map(Path, paths), file_numbers):
        rows, *rest = _read_file(path, no)
        summary.add(rows, *rest)
        parts.append(rows)
    rows = pd.concat(parts, ignore_index=True)
    rows["station"] = pd.Categorical(rows["station"].astype(str))  # sorted categories: sorts as the ids do
    return rows.sort_values(["station", "time"], kind="stable", ignore_index=True), summary.record()


def chunk_size(years: float) -> int:
    """Stations gridded at once in a batch of a record of ``years`` (:data:`CHUNK_STATION_YEARS`)."""
    return max(1, int(CHUNK_STATION_YEARS / max(1.0, years)))


def chunk_starts(batches: Sequence[Sequence[str]], years: float) -> list[str]:
    """Return the first station of every chunk of every batch (each batch's stations sorted).

    Where a parsing job cuts its row groups (:func:`parse_group`), so that each of :func:`grid_batch`'s reads is one
    chunk's rows.
    """
    k = chunk_size(years)
    return [s for b in batches for s in sorted(b)[::k]]


def _batch_slices(rows: pd.DataFrame, split_at: Sequence[str]) -> list[slice]:
    """Slices of rows sorted by station (sorted categories) that start at each id of ``split_at``."""
    cut = np.searchsorted(np.asarray(rows["station"].cat.categories, dtype=object), np.asarray(split_at, dtype=object))
    edges = np.unique(np.r_[0, np.searchsorted(rows["station"].cat.codes.to_numpy(), cut), len(rows)])
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


def parse_group(
    paths: Sequence[str | os.PathLike],
    file_numbers: Sequence[int],
    rows_path: str | os.PathLike,
    summary_path: str | os.PathLike,
    split_at: Sequence[str] = (),
) -> dict:
    """:func:`parse_files` streamed to Parquet.

    One file in memory at a time, its rows (sorted by station) written as row groups of at most :data:`ROW_GROUP` rows
    that never straddle a station of ``split_at`` (the first station of each chunk of each batch, :func:`chunk_starts`),
    so that a chunk's read, by the row groups' station statistics, reads its own rows only; then the summary (JSON).
    Returns the summary.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    summary, writer = _Summary(paths), None
    with atomic_output(rows_path) as tmp:
        try:
            for path, no in zip(map(Path, paths), file_numbers):
                rows, *rest = _read_file(path, no)
                summary.add(rows, *rest)
                table = pa.Table.from_pandas(rows, preserve_index=False)
                table = table.cast(table.schema.set(0, pa.field("station", pa.string())))
                writer = writer or pq.ParquetWriter(tmp, table.schema)
                for part in _batch_slices(rows, split_at):
                    writer.write_table(table.slice(part.start, part.stop - part.start), row_group_size=ROW_GROUP)
        finally:
            if writer is not None:
                writer.close()
    record = summary.record()
    write_text(json.dumps(record, indent=1), summary_path)
    return record


def read_summary(path: str | os.PathLike) -> dict:
    """Read a parsing job's summary (JSON)."""
    return json.loads(Path(path).read_text())


def parsed_loader(paths: Sequence[str | os.PathLike]) -> Callable[[Sequence[str]], pd.DataFrame]:
    """Rows of given stations from the groups' Parquet files.

    Each file's footer is read once, and of its row groups only those whose station range meets the wanted stations' are
    read (the stations of a chunk are a range of the sorted ids, and :func:`parse_group` cuts row groups where chunks
    start).
    """
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    files = [pq.ParquetFile(p, read_dictionary=["station"]) for p in paths]
    spans = [_station_spans(f.metadata) for f in files]

    def load(stations: Sequence[str]) -> pd.DataFrame:
        want = sorted(str(s) for s in stations)
        lo, hi = want[0], want[-1]
        tables = []
        for f, span in zip(files, spans):
            hit = [i for i, (a, b) in enumerate(span) if a <= hi and b >= lo]
            if hit:
                t = f.read_row_groups(hit)
                tables.append(t.filter(pc.is_in(t["station"].cast(pa.string()), value_set=pa.array(want))))
        tables = [t for t in tables if t.num_rows]
        if not tables:
            return pd.DataFrame(columns=["station", "time", "ztd_mm"])
        rows = pa.concat_tables(tables).unify_dictionaries().to_pandas()  # station: one categorical
        ids = rows["station"]
        return rows.assign(station=ids.cat.reorder_categories(sorted(ids.cat.categories)))

    return load


def _station_spans(meta) -> list[tuple[str, str]]:
    """Smallest and largest station id of every row group (from the footer's statistics)."""
    col = meta.schema.names.index("station")
    out = []
    for i in range(meta.num_row_groups):
        st = meta.row_group(i).column(col).statistics
        out.append((st.min, st.max) if st is not None and st.has_min_max else ("", "\U0010ffff"))
    return out


@dataclass(frozen=True)
class GridPlan:
    """The fleet's grid and coordinates, decided once from every group's summary.

    Attributes
    ----------
    kind : {"suominet", "products"}
    start, end : numpy.datetime64
        1 January of the first year and of the year after the last (the grid is ``[start + offset, end)``).
    step_s, offset_s : float
        The grid step and its offset from ``start``, s.
    coords : pandas.DataFrame
        Indexed by station: ``lat_deg``, ``lon_deg``, ``height_m`` and, from products, ``site_code``.
    """

    kind: str
    start: np.datetime64
    end: np.datetime64
    step_s: float
    offset_s: float
    coords: pd.DataFrame

    @property
    def source(self) -> str:
        """The ``source`` attribute of the residuals: SuomiNet, or network products."""
        return SUOMINET_SOURCE if self.kind == "suominet" else PRODUCTS_SOURCE

    def to_json(self, path: str | os.PathLike) -> None:
        """Write the plan as JSON at ``path``."""
        record = {
            "kind": self.kind,
            "start": str(self.start),
            "end": str(self.end),
            "step_s": self.step_s,
            "offset_s": self.offset_s,
            "coords": json.loads(self.coords.to_json(orient="index")),
        }
        write_text(json.dumps(record, indent=1), path)

    @classmethod
    def from_json(cls, path: str | os.PathLike) -> GridPlan:
        """Read a plan written by :meth:`to_json`."""
        r = json.loads(Path(path).read_text())
        coords = pd.DataFrame.from_dict(r["coords"], orient="index")
        return cls(
            r["kind"],
            np.datetime64(r["start"], "ns"),
            np.datetime64(r["end"], "ns"),
            r["step_s"],
            r["offset_s"],
            coords,
        )


def fleet_coordinates(sites: pd.DataFrame) -> pd.DataFrame:
    """One position per station from the files' site tables.

    A station's long (9-character) code is kept over a 1.00 file's 4-character one, and two long codes on one id are an
    error naming both.
    """
    coords = sites.set_index("station")
    if coords["site_code"].notna().any():
        long = coords["site_code"].fillna("").str.len() > 4
        codes = coords[long].groupby(level=0)["site_code"].unique()
        clash = codes[codes.map(len) > 1]
        if len(clash):
            raise InputError(
                "ztd.files", f"site codes {' and '.join(clash.iloc[0])} in different files give one id", clash.index[0]
            )
        coords = pd.concat([coords[long], coords[~long]])
    return coords[~coords.index.duplicated(keep="first")]


def _grid_step(summaries: Sequence[dict], where: str) -> float:
    """Return the one sampling interval the files state, else the median of the groups' epoch spacings."""
    stated = {s for r in summaries for s in r["sampling_s"]}
    if len(stated) > 1:
        raise InputError(where, f"the files state sampling intervals {sorted(stated)} s: one run takes one")
    if stated:
        return float(stated.pop())
    spacing = [r["spacing_s"] for r in summaries if r["spacing_s"]]
    if not spacing:
        raise InputError(where, "no sampling interval stated and too few epochs to tell it")
    return float(np.median(spacing))


def _year_start(t: str, after: bool = False) -> np.datetime64:
    return np.datetime64(f"{int(t[:4]) + int(after)}-01-01T00:00:00", "ns")


def plan_grid(
    summaries: Sequence[dict],
    stations_csv: str | os.PathLike | None = None,
    *,
    sample_interval_s: float | None = None,
    offset_s: float | None = None,
    expected: Sequence[str] | None = None,
) -> GridPlan:
    """Return the fleet's grid and coordinates from every group's summary (:func:`parse_files`).

    SuomiNet: 30-minute epochs at hh:15 and hh:45 (``sample_interval_s`` 1800, ``offset_s`` 900 unless
    given), coordinates from ``stations_csv`` (required). Products: the step the files state (or
    ``sample_interval_s``), offset 0, coordinates from ``stations_csv`` when given, else from the files.
    ``expected``: the stations the workflow planned its batches for; one without any epoch is an error.
    """
    where = summaries[0]["files"][0] if summaries and summaries[0]["files"] else "ztd.files"
    kinds = {r["kind"] for r in summaries}
    if len(kinds) != 1:
        raise InputError(where, "SuomiNet files and network products in one run: give one kind")
    kind = kinds.pop()
    with_rows = sorted({s for r in summaries for s in r["stations"]})
    empty = sorted(set(expected or ()) - set(with_rows))
    if empty:
        raise InputError(
            where, "listed in a file's SITE/ID or coordinates but without any epoch in any file", ", ".join(empty)
        )
    if kind == "suominet":
        if not stations_csv:
            raise InputError(where, "SuomiNet files need station coordinates (config ztd.stations_csv)")
        step, off = sample_interval_s or 1800.0, 900.0 if offset_s is None else offset_s
    else:
        step, off = sample_interval_s or _grid_step(summaries, where), offset_s or 0.0
    if stations_csv:
        coords = read_station_coordinates(stations_csv)
    else:
        sites = [pd.DataFrame(r["sites"], columns=["station", *_SITE_COLUMNS]) for r in summaries]
        coords = fleet_coordinates(pd.concat(sites, ignore_index=True))
    missing = sorted(set(with_rows) - set(coords.index))
    if missing:
        raise InputError(
            stations_csv or where,
            "no coordinates for these stations (Bernese files carry none: give ztd.stations_csv)",
            station=", ".join(missing),
        )
    t0 = min(r["t_min"] for r in summaries if r["t_min"])
    t1 = max(r["t_max"] for r in summaries if r["t_max"])
    keep = [c for c in ("lat_deg", "lon_deg", "height_m", "site_code") if c in coords]
    return GridPlan(kind, _year_start(t0), _year_start(t1, after=True), step, off, coords.loc[with_rows, keep])


def _chunk(rows: pd.DataFrame, plan: GridPlan, screen: Mapping) -> tuple[xr.Dataset, pd.DataFrame]:
    dropped = pd.Series(dtype=np.int64)
    if plan.kind == "products":
        rows, dropped = resolve_duplicates([rows])
    by_site = {
        str(s): g.drop(columns="station").reset_index(drop=True) for s, g in rows.groupby("station", observed=True)
    }
    ds, rejected = grid_fleet(
        by_site,
        plan.coords,
        sample_interval_s=plan.step_s,
        offset_s=plan.offset_s,
        source=plan.source,
        span=(plan.start, plan.end),
        **screen,
    )
    extra = pd.DataFrame({"station": dropped.index, "reason": "duplicate_file", "count": dropped.to_numpy()})
    return ds, pd.concat([rejected, extra[extra["count"] > 0]], ignore_index=True)


def grid_batch(
    load: Callable[[Sequence[str]], pd.DataFrame],
    plan: GridPlan,
    stations: Sequence[str],
    *,
    pressure_range_hpa: Mapping[str, tuple[float, float]] | None = None,
    barometer_faults: Mapping[str, list[tuple[str, str]]] | None = None,
    outlier_k: float = 6.0,
    ztd_range_m: tuple[float, float] = (1.0, 3.0),
    chunk_stations: int | None = None,
) -> tuple[xr.Dataset, pd.DataFrame]:
    """Grid a batch of stations on the fleet's grid, ``chunk_stations`` at a time.

    By default :data:`CHUNK_STATION_YEARS` over the record's years. Returns the dataset of
    :func:`tropobound.io.ztd.grid_fleet` and every rejection counted per station and reason (with ``duplicate_file`` for
    the epochs other files gave too).
    """
    screen = {
        "pressure_range_hpa": pressure_range_hpa,
        "barometer_faults": barometer_faults,
        "outlier_k": outlier_k,
        "ztd_range_m": ztd_range_m,
    }
    ids = sorted(map(str, stations))
    chunk_stations = chunk_stations or chunk_size(int(str(plan.end)[:4]) - int(str(plan.start)[:4]))
    parts, rejected = [], []
    for i in range(0, len(ids), chunk_stations):
        chunk = ids[i : i + chunk_stations]
        rows = load(chunk)
        missing = sorted(set(chunk) - {str(s) for s in rows["station"].unique()})
        if missing:
            raise InputError("ztd.files", "no epoch of this station in any file", ", ".join(missing))
        ds, rej = _chunk(rows, plan, screen)
        parts.append(ds)
        rejected.append(rej)
    ds = xr.concat(parts, "station") if len(parts) > 1 else parts[0]
    if "site_code" in plan.coords:
        codes = plan.coords.loc[ds["station"].values, "site_code"].fillna("").to_numpy(str)
        ds = ds.assign_coords(site_code=("station", codes))
        ds["site_code"].attrs["long_name"] = "the product's site code"
    table = pd.concat(rejected, ignore_index=True).sort_values(["station", "reason"], ignore_index=True)
    return ds, table


def _one_process(
    paths: Sequence[str | os.PathLike], stations_csv, plan_kw: Mapping, screen: Mapping
) -> tuple[xr.Dataset, pd.DataFrame]:
    """Return the three steps in this process: all files one group, all stations one batch."""
    paths = sorted(map(str, paths))
    if not paths:
        raise InputError(str(stations_csv or "ztd.files"), "no measured-delay file given")
    rows, summary = parse_files(paths, range(len(paths)))
    plan = plan_grid([summary], stations_csv, **plan_kw)
    by_station = rows.groupby("station", sort=False, observed=True)
    return grid_batch(
        lambda ids: pd.concat([by_station.get_group(s) for s in ids], ignore_index=True),
        plan,
        summary["stations"],
        **screen,
    )


def suominet_fleet(
    paths: Sequence[str | os.PathLike],
    stations_csv: str | os.PathLike,
    *,
    sample_interval_s: float = 1800.0,
    offset_s: float = 900.0,
    pressure_range_hpa: Mapping[str, tuple[float, float]] | None = None,
    barometer_faults: Mapping[str, list[tuple[str, str]]] | None = None,
    outlier_k: float = 6.0,
    ztd_range_m: tuple[float, float] = (1.0, 3.0),
) -> tuple[xr.Dataset, pd.DataFrame]:
    """SuomiNet files of several stations and years as one fleet dataset on a uniform grid (in one process).

    Parameters
    ----------
    paths : sequence of path-like
        ``.plt`` files; several years per station are concatenated.
    stations_csv : path-like
        ``station, lat_deg, lon_deg, height_m`` (ellipsoidal) per station.
    sample_interval_s, offset_s : float
        The grid: SuomiNet epochs are at hh:15 and hh:45, i.e. 30 min steps
        offset by 15 min. An epoch more than 2 min off the grid is rejected.
    pressure_range_hpa : mapping, optional
        Per station, the plausible surface pressure range; readings outside
        are barometer errors (meteorology set to NaN, ZTD kept).
    barometer_faults : mapping, optional
        Per station, ``[(start, end), ...]`` intervals of a known faulty
        barometer (meteorology set to NaN).
    outlier_k : float
        ZTD outliers: farther than ``outlier_k`` robust sd from a one-day running median.
    ztd_range_m : (float, float)
        Plausible zenith total delays, m (:func:`tropobound.io.ztd.grid_fleet`).

    Returns
    -------
    dataset : xarray.Dataset
        ``ztd`` (mm) and ``pressure``, ``temperature``, ``relative_humidity``
        on ``(station, time)``; ``lat``, ``lon``, ``height`` per station.
    rejections : pandas.DataFrame
        One row per station and reason with the count of epochs (or met
        readings) removed.
    """
    if not list(paths):
        raise InputError(str(stations_csv), "no SuomiNet file given")
    screen = {
        "pressure_range_hpa": pressure_range_hpa,
        "barometer_faults": barometer_faults,
        "outlier_k": outlier_k,
        "ztd_range_m": ztd_range_m,
    }
    return _one_process(paths, stations_csv, {"sample_interval_s": sample_interval_s, "offset_s": offset_s}, screen)


def network_fleet(
    paths: Sequence[str | os.PathLike],
    stations_csv: str | os.PathLike | None = None,
    *,
    sample_interval_s: float | None = None,
    outlier_k: float = 6.0,
    ztd_range_m: tuple[float, float] = (1.0, 3.0),
) -> tuple[xr.Dataset, pd.DataFrame]:
    """Network products as one fleet dataset (in one process).

    Troposphere SINEX (1.00 and 2.00, daily and weekly, gzipped or not), NGL station-year archives and Bernese ``.TRP``
    files, mixed in one run.

    Each file is read by its own description (:mod:`tropobound.io.sinex`, :mod:`tropobound.io.networks`).
    The same station and epoch in several files (day boundaries, overlapping weeks, several analysis
    centres) is resolved by one rule (:func:`~tropobound.io.sinex.resolve_duplicates`): the estimate of the
    file whose solution interval is centred nearest the epoch; the others are counted per station as
    ``duplicate_file`` in the rejections. Coordinates come from ``stations_csv`` when given (the project's
    csv or NGL's ``llh`` list, :func:`~tropobound.io.networks.read_station_coordinates`), else from the
    files (Bernese files carry none). The grid step is the files' sampling interval unless given (files
    that disagree are an error); epochs are whole multiples of it from 00:00.
    """
    screen = {"outlier_k": outlier_k, "ztd_range_m": ztd_range_m}
    return _one_process(paths, stations_csv, {"sample_interval_s": sample_interval_s}, screen)


def read_ztd_files(paths: list, stations_csv: str | None = None, **kw) -> tuple[xr.Dataset, pd.DataFrame]:
    """Read SuomiNet files, or network products (SINEX, NGL, Bernese, these mixed), to one fleet dataset.

    SuomiNet files and products mixed, or SuomiNet files without ``stations_csv``, are errors of
    :func:`parse_files` and :func:`plan_grid`.
    """
    if not any(is_plt(p) for p in paths):
        return network_fleet(paths, stations_csv, **{k: kw[k] for k in ("outlier_k", "ztd_range_m") if k in kw})
    return suominet_fleet(paths, stations_csv, **kw)
