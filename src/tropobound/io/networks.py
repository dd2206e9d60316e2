"""Network products other than SINEX_TRO files: NGL station-year archives and Bernese ``.TRP`` files.

**NGL** (Nevada Geodetic Laboratory, ``geodesy.unr.edu``; README_trop2)
distributes per station and year a ZIP archive ``SITE.YYYY.trop.zip`` of
daily gzipped troposphere SINEX files ``SITE.YYYY.DDD.trop.gz`` at 5 minutes.
Their ``TROP/DESCRIPTION`` names fields that do not match the data (NGL's own
README), so the columns are read from the solution block's header line
(``*SITE ____EPOCH___ TROTOT _SIG TRWET _SIG TGNTOT _SIG TGETOT _SIG WVAPOR
_SIG MTEMP _SIG``: delays and water vapour in mm, mean temperature in K),
refused when it has no ``TROTOT``; NGL's documented interchange of the two
gradient columns (and their sigmas) is undone. The station is the
archive's 4-character name, checked against every daily file's site and
member name. Coordinates come from NGL's station list (``llh``: ``SITE lat
lon height``, longitude 0-360) given as ``ztd.stations_csv``, else from the
files' ``SITE/ID`` (degrees, minutes, seconds).

**Bernese** ``.TRP`` files (Bernese GNSS Software, troposphere estimates):
six header lines (title, rule, ``A PRIORI MODEL ... TABULAR INTERVAL``, the
column header), then per station and epoch ``STATION NAME`` (4-character id
and DOMES number), flag, epoch ``YYYY MM DD HH MM SS`` (and an optional end),
``MOD_U`` (a priori zenith delay, m), ``CORR_U`` (estimated correction),
``SIGMA_U``, ``TOTAL_U`` (their sum) and the gradients. Read by
:func:`pandas.read_fwf` on the layout's columns; ``TOTAL_U`` must equal
``MOD_U + CORR_U`` (to 0.1 mm), else the line is named. Coordinates from the
station csv (``ztd.stations_csv``).
"""

from __future__ import annotations

import gzip
import io
import os
import re
import zipfile
import zlib
from pathlib import Path

import numpy as np
import pandas as pd

from tropobound.errors import InputError
from tropobound.ids import check_id
from tropobound.io.sinex import sinex_blocks, sinex_epochs, site_ids, solution_block

__all__ = [
    "is_ngl",
    "ngl_station",
    "is_bernese",
    "read_ngl",
    "read_bernese_trp",
    "read_station_coordinates",
    "NGL_UNITS",
]

#: NGL's columns and the factor of their values over SI (mm for delays and water vapour; K).
NGL_UNITS = {"TROTOT": 1e3, "TRWET": 1e3, "TGNTOT": 1e3, "TGETOT": 1e3, "WVAPOR": 1e3, "MTEMP": 1.0}

_NGL_ARCHIVE = re.compile(r"^(?P<site>[A-Za-z0-9]{4})\.(?P<year>\d{4})\.trop\.zip$")
_NGL_DAILY = re.compile(r"^(?P<site>[A-Za-z0-9]{4})\.(?P<year>\d{4})\.(?P<doy>\d{3})\.trop(\.gz)?$")
#: Bernese TRP columns (0-based, end exclusive): name (id and DOMES), flag, start, end, MOD_U, CORR_U, SIGMA_U, TOTAL_U.
_BERNESE_COLUMNS = [(0, 19), (19, 20), (20, 43), (43, 66), (66, 75), (75, 84), (84, 92), (92, 100)]


def is_ngl(path: str | os.PathLike) -> bool:
    """NGL by name: a station-year archive ``SITE.YYYY.trop.zip`` or a daily ``SITE.YYYY.DDD.trop.gz``."""
    name = Path(path).name
    return bool(_NGL_ARCHIVE.match(name) or _NGL_DAILY.match(name))


def ngl_station(path: str | os.PathLike) -> str:
    """Return the station an NGL file holds, by its name (``SITE.YYYY.trop.zip``, ``SITE.YYYY.DDD.trop.gz``)."""
    m = _NGL_ARCHIVE.match(Path(path).name) or _NGL_DAILY.match(Path(path).name)
    if m is None:
        raise InputError(path, "not an NGL troposphere file (SITE.YYYY.trop.zip or SITE.YYYY.DDD.trop.gz)")
    return check_id(m["site"].upper(), path)


def is_bernese(path: str | os.PathLike) -> bool:
    """Whether the path is a Bernese troposphere file by name: ``.TRP`` (any case), optionally gzipped."""
    name = Path(path).name.lower()
    return name.endswith(".trp") or name.endswith(".trp.gz")


def _ngl_members(path: Path) -> list[tuple[str, bytes]]:
    """Return the daily files of an NGL archive (or the one daily file), decompressed."""
    try:
        if path.suffix == ".zip":
            with zipfile.ZipFile(path) as z:
                names = sorted(n for n in z.namelist() if not n.endswith("/"))
                return [(n, gzip.decompress(z.read(n)) if n.endswith(".gz") else z.read(n)) for n in names]
        data = path.read_bytes()
        return [(path.name, gzip.decompress(data) if path.suffix == ".gz" else data)]
    except (OSError, EOFError, zlib.error, zipfile.BadZipFile, gzip.BadGzipFile) as exc:
        raise InputError(path, f"cannot be read ({type(exc).__name__}: {exc})") from exc


def _ngl_columns(block: bytes, where: str) -> list[str]:
    """Return the solution's columns from its ``*SITE`` header line, each ``_SIG`` named after the column before it."""
    header = next((ln for ln in block.decode("ascii", "replace").splitlines() if ln.startswith("*SITE")), None)
    if header is None:
        raise InputError(where, "TROP/SOLUTION has no *SITE header line naming its columns (NGL's layout)")
    names = header[1:].split()[2:]
    cols = [f"{names[k - 1]}_SIG" if n == "_SIG" and k else n for k, n in enumerate(names)]
    if "TROTOT" not in cols:
        raise InputError(where, f"the solution's columns ({' '.join(names)}) have no TROTOT (zenith total delay)")
    unknown = sorted(set(c.removesuffix("_SIG") for c in cols) - set(NGL_UNITS))
    if unknown:
        raise InputError(where, f"columns {unknown} are not in NGL's documented layout; their units are unknown")
    return cols


def _ngl_daily(name: str, data: bytes, site: str, archive: Path) -> pd.DataFrame:
    where = f"{archive}: {name}" if archive.name != name else str(archive)
    m = _NGL_DAILY.match(Path(name).name)
    if m is None or m["site"].upper() != site:
        raise InputError(archive, f"member {name!r} is not a daily file of station {site} (SITE.YYYY.DDD.trop.gz)")
    sx = sinex_blocks(data, Path(where))
    if "TROP/SOLUTION" not in sx.blocks:
        raise InputError(where, "no TROP/SOLUTION block")
    a, b = sx.blocks["TROP/SOLUTION"]
    cols = _ngl_columns(sx.data[a:b], where)
    df, numbers = solution_block(sx, cols, Path(where))
    other = sorted(set(df["site"].astype(str).str.upper()) - {site})
    if other:
        raise InputError(where, f"holds site {other[0]}, not the archive's station {site}", station=site)
    t = sinex_epochs(df["year"].to_numpy(), df["doy"].to_numpy(), df["sec"].to_numpy(), where, numbers)
    out = pd.DataFrame({"station": site, "time": t, "ztd_mm": df["TROTOT"].to_numpy() * 1e3 / NGL_UNITS["TROTOT"]})
    out["ztd_std_mm"] = df["TROTOT_SIG"].to_numpy() if "TROTOT_SIG" in df else np.nan
    for c in ("TGNTOT", "TGETOT"):  # NGL: the north and east gradient columns (and sigmas) are interchanged
        if c in df:
            out["gradient_" + ("east" if c == "TGNTOT" else "north") + "_mm"] = df[c].to_numpy()
    noon = np.datetime64(f"{m['year']}-01-01T12:00", "ns") + np.timedelta64(int(m["doy"]) - 1, "D")
    return out.assign(line=numbers, centre=noon)  # the member's own day: what duplicates are resolved by


def read_ngl(path: str | os.PathLike) -> tuple[str, pd.DataFrame, pd.DataFrame]:
    """Return an NGL station-year archive (or one daily file): the station, its epochs, and ``SITE/ID`` coordinates.

    Returns
    -------
    station : str
        The 4-character id (the archive's name; every member must agree).
    solution : pandas.DataFrame
        ``station``, ``time``, ``ztd_mm``, ``ztd_std_mm``, the gradients
        (``gradient_north_mm``, ``gradient_east_mm``, NGL's interchange undone), ``line``.
    coords : pandas.DataFrame
        From the first member's ``SITE/ID`` (empty when it has none).
    """
    path = Path(path)
    site = ngl_station(path)
    members = _ngl_members(path)
    if not members:
        raise InputError(path, "the archive holds no daily file", station=site)
    days = [_ngl_daily(n, d, site, path) for n, d in members]
    coords = _site_id_positions(members[0][1], path)
    return site, pd.concat(days, ignore_index=True), coords


def _site_id_positions(data: bytes, path: Path) -> pd.DataFrame:
    """Return the member's ``SITE/ID`` positions (SINEX 1.00: degrees, minutes, seconds; :func:`.sinex.site_ids`)."""
    rows = site_ids(sinex_blocks(data, path), path, dms=True)
    return pd.DataFrame.from_dict(rows, orient="index", columns=["lat_deg", "lon_deg", "height_m"])


def read_bernese_trp(path: str | os.PathLike) -> pd.DataFrame:
    """Read a Bernese ``.TRP`` file: ``station``, ``domes``, ``time``, ``ztd_mm`` (``TOTAL_U``), its sigma, ``line``.

    Raises
    ------
    InputError
        Not the layout (no ``A PRIORI MODEL`` / ``STATION NAME`` header), a malformed
        line, or ``TOTAL_U`` different from ``MOD_U + CORR_U``; naming the file and line.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
        text = (gzip.decompress(raw) if path.suffix.lower() == ".gz" else raw).decode("ascii", "replace")
    except (OSError, EOFError, zlib.error, gzip.BadGzipFile) as exc:
        raise InputError(path, f"cannot be read ({type(exc).__name__}: {exc})") from exc
    lines = text.splitlines()
    head = next((k for k, ln in enumerate(lines[:10]) if "STATION NAME" in ln and "TOTAL_U" in ln), None)
    if head is None or not any("A PRIORI MODEL" in ln for ln in lines[:head]):
        raise InputError(path, "not a Bernese troposphere file: no A PRIORI MODEL and STATION NAME ... TOTAL_U header")
    numbers = [k + 1 for k in range(head + 1, len(lines)) if lines[k].strip()]
    body = "\n".join(lines[k - 1] for k in numbers)
    names = ["name", "flag", "start", "end", "mod_u", "corr_u", "sigma_u", "total_u"]
    df = pd.read_fwf(io.StringIO(body), colspecs=_BERNESE_COLUMNS, names=names, dtype=str, header=None)
    df = df.assign(line=numbers[: len(df)])
    parts = df["name"].fillna("").str.split()
    df["id"], df["domes"] = parts.str[0], parts.str[1].fillna("")
    num = df[["mod_u", "corr_u", "sigma_u", "total_u"]].apply(pd.to_numeric, errors="coerce")
    t = pd.to_datetime(df["start"], format="%Y %m %d %H %M %S", errors="coerce")
    bad = num[["mod_u", "corr_u", "total_u"]].isna().any(axis=1) | t.isna() | df["id"].isna()
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise InputError(
            path,
            f"line {df['line'][i]}: not a Bernese troposphere line (station, epoch, MOD_U, CORR_U, "
            "SIGMA_U, TOTAL_U in their columns)",
        )
    off = (num["mod_u"] + num["corr_u"] - num["total_u"]).abs() > 1e-4
    if off.any():
        i = int(np.flatnonzero(off.to_numpy())[0])
        raise InputError(
            path,
            f"line {df['line'][i]}: TOTAL_U {num['total_u'][i]} m is not MOD_U + CORR_U = "
            f"{num['mod_u'][i] + num['corr_u'][i]:.5f} m",
            station=str(df["id"][i]),
        )
    ids = [check_id(s.upper(), f"{path}: line {n}") for s, n in zip(df["id"], df["line"])]
    return pd.DataFrame(
        {
            "station": ids,
            "domes": df["domes"].to_numpy(str),
            "time": t.to_numpy("datetime64[ns]"),
            "ztd_mm": 1e3 * num["total_u"].to_numpy(),
            "ztd_std_mm": 1e3 * num["sigma_u"].to_numpy(),
            "line": df["line"].to_numpy(),
        }
    )


def read_station_coordinates(path: str | os.PathLike) -> pd.DataFrame:
    """Station positions.

    The project's csv (``station, lat_deg, lon_deg, height_m``) or NGL's ``llh`` list (``SITE lat lon height`` by
    whitespace, longitude 0-360), checked to lie on the Earth.
    """
    path = Path(path)
    try:
        first = path.read_text(errors="replace").split("\n", 1)[0]
        if "station" in first and "," in first:
            df = pd.read_csv(path).set_index("station")
        else:
            df = pd.read_csv(
                path, sep=r"\s+", header=None, comment="#", names=["station", "lat_deg", "lon_deg", "height_m"]
            )
            df = df.set_index("station")
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        raise InputError(path, f"cannot be read as station coordinates ({exc})") from exc
    need = {"lat_deg", "lon_deg", "height_m"}
    if not need <= set(df.columns):
        raise InputError(path, f"station coordinates need columns station, {', '.join(sorted(need))}")
    df = df[sorted(need)].apply(pd.to_numeric, errors="coerce")
    bad = ~(df["lat_deg"].between(-90, 90) & df["lon_deg"].between(-360, 360) & df["height_m"].between(-500, 9000))
    if bad.any():
        s = str(df.index[bad.to_numpy()][0])
        r = df.loc[s]
        raise InputError(
            path,
            f"latitude {r['lat_deg']}, longitude {r['lon_deg']}, height {r['height_m']} m is not a place on the Earth "
            "(latitude -90..90, longitude -360..360, height -500..9000 m)",
            station=s,
        )
    df.index = [str(s).upper() for s in df.index]
    return df.assign(lon_deg=(df["lon_deg"] + 180) % 360 - 180)
