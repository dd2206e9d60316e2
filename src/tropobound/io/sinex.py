"""Troposphere SINEX (SINEX_TRO 1.00 and 2.00): read by the file's own description, vectorised.

The columns of ``TROP/SOLUTION`` are never assumed: SINEX_TRO 1.00 names
them in ``TROP/DESCRIPTION`` as ``SOLUTION_FIELDS_1`` (``TROTOT`` in mm),
2.00 as ``TROPO PARAMETER NAMES`` with ``TROPO PARAMETER UNITS`` (the factor
a value in SI units was multiplied by: ``1e+03`` for mm) and ``TROPO
PARAMETER WIDTH``. A file without a description of its columns, or whose
description has no ``TROTOT``, is refused naming the file.

Site codes are 4 characters (1.00) or 9 (2.00, e.g. ``ZIMM00CHE``); the
station id is the first four, upper case, and the long code is kept (two
long codes with one 4-character id are an error naming both). Coordinates
come from ``TROP/STA_COORDINATES`` (1.00) or ``SITE/COORDINATES`` (2.00),
Cartesian X, Y, Z in m; else from ``SITE/ID``'s approximate longitude,
latitude and ellipsoidal height. Epochs are ``YY:DOY:SSSSS`` or
``YYYY:DOY:SSSSS``.

Parsing is by blocks: the blocks are found by one regular-expression pass
over the text; a ``TROP/SOLUTION`` whose lines all sit in the same columns
(as the format writes them) is read column by column by
:func:`~tropobound.io.fixed_width.read_fixed_width`, any other by one
whitespace :func:`pandas.read_csv` (the epoch's colons read as separators,
typed columns), and epochs are converted as arrays, so no Python runs per
data line (``benchmarks/ztd_read.py``); only a file already found malformed
is scanned line by line, to name the line.
"""

from __future__ import annotations

import gzip
import io
import os
import re
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from tropobound.errors import InputError
from tropobound.ids import check_id
from tropobound.io.fixed_width import read_fixed_width

__all__ = [
    "SinexTro",
    "read_sinex_tro",
    "sinex_blocks",
    "solution_block",
    "site_ids",
    "sinex_epochs",
    "ecef_to_geodetic",
    "resolve_duplicates",
    "sinex_site_codes",
    "is_sinex",
]

#: ``TROP/DESCRIPTION`` keywords read (longest first, so that a keyword is not taken for a shorter one).
_KEYWORDS = (
    "TROPO PARAMETER NAMES",
    "TROPO PARAMETER UNITS",
    "TROPO PARAMETER WIDTH",
    "TROPO SAMPLING INTERVAL",
    "SOLUTION_FIELDS_1",
    "SAMPLING INTERVAL",
    "SAMPLING TROP",
    "TIME SYSTEM",
)


@dataclass(frozen=True)
class SinexTro:
    """One troposphere SINEX file, read.

    Attributes
    ----------
    path : pathlib.Path
    version : str
        ``"1.00"`` or ``"2.00"`` (the header's).
    solution : pandas.DataFrame
        ``station`` (4-character id), ``time`` (datetime64[ns]), ``ztd_mm``,
        ``ztd_std_mm`` (NaN where the file has no sigma), ``line`` (the line
        number in the file).
    coords : pandas.DataFrame
        Indexed by station: ``lat_deg``, ``lon_deg``, ``height_m`` (ellipsoidal),
        ``site_code`` (the file's code), ``name`` (``SITE/ID``'s description).
    interval : tuple of numpy.datetime64
        The header's solution start and end.
    sampling_s : float or None
        The description's sampling interval, s.
    description : dict
    """

    path: Path
    version: str
    solution: pd.DataFrame
    coords: pd.DataFrame
    interval: tuple
    sampling_s: float | None
    description: dict = field(default_factory=dict)


def ecef_to_geodetic(x, y, z):
    """Earth-centred Cartesian coordinates (m) to GRS80 latitude, longitude (deg) and ellipsoidal height (m).

    Bowring's initial value and five fixed-point iterations (well below 1e-9 deg
    and 1 mm for terrestrial points); arrays or scalars.
    """
    a, f = 6378137.0, 1 / 298.257222101
    e2 = f * (2 - f)
    x, y, z = (np.asarray(v, float) for v in (x, y, z))
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    lat = np.arctan2(z, p * (1 - e2))
    for _ in range(5):
        N = a / np.sqrt(1 - e2 * np.sin(lat) ** 2)
        h = p / np.cos(lat) - N
        lat = np.arctan2(z, p * (1 - e2 * N / (N + h)))
    N = a / np.sqrt(1 - e2 * np.sin(lat) ** 2)
    h = p / np.cos(lat) - N
    out = np.degrees(lat), np.degrees(lon), h
    return tuple(float(v) for v in out) if np.ndim(out[0]) == 0 else out


def sinex_epochs(year: np.ndarray, doy: np.ndarray, sec: np.ndarray, path, lines: np.ndarray) -> np.ndarray:
    """``YY(YY):DOY:SSSSS`` fields as datetime64[ns], checked; a bad one is an error naming its line.

    Two-digit years are 1950-2049 (SINEX's rule).
    """
    year = np.where(year < 50, year + 2000, np.where(year < 100, year + 1900, year)).astype(np.int64)
    leap = (year % 4 == 0) & ((year % 100 != 0) | (year % 400 == 0))
    bad = (doy < 1) | (doy > 365 + leap) | (sec < 0) | (sec > 86400)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(
            path,
            f"line {int(lines[i])}: bad SINEX epoch {int(year[i])}:{int(doy[i]):03d}:{int(sec[i]):05d} "
            "(day of year or seconds out of range)",
        )
    y0 = int(year.min()) if year.size else 1970
    starts = (np.arange(y0, int(year.max(initial=y0)) + 1) - 1970).astype("datetime64[Y]").astype("datetime64[ns]")
    seconds = (doy.astype(np.int64) - 1) * 86400 + sec.astype(np.int64)
    return starts[year - y0] + seconds * np.timedelta64(1_000_000_000, "ns")


def _read_bytes(path: Path) -> bytes:
    opener = gzip.open if path.suffix.lower() == ".gz" else open
    try:
        with opener(path, "rb") as fh:
            return fh.read()
    except (OSError, EOFError, zlib.error) as exc:
        raise InputError(path, f"cannot be read ({type(exc).__name__}: {exc})") from exc


@dataclass(frozen=True)
class _Text:
    """A SINEX file's bytes and its blocks: name -> (first byte of the body, end of the body)."""

    data: bytes
    blocks: dict

    def line_of(self, pos: int) -> int:
        """1-based line number of the byte at ``pos``."""
        return _line_at(self.data, pos)

    def rows(self, name: str) -> list[tuple[int, str]]:
        """Return the data lines of a (small) block with their line numbers; comments and blank lines left out."""
        if name not in self.blocks:
            return []
        a, b = self.blocks[name]
        first = self.line_of(a)
        text = self.data[a:b].decode("utf-8", "replace")
        return [(first + k, t) for k, t in enumerate(text.splitlines()) if t[:1] == " " and t.strip()]


def _line_at(data: bytes, pos: int) -> int:
    """1-based number of the line holding byte ``pos``."""
    return data.count(b"\n", 0, pos) + 1


#: A line that opens or closes a block.
_MARK = re.compile(rb"\n[+-]")


def sinex_blocks(data: bytes, path: Path) -> _Text:
    """Find the blocks by their ``+``/``-`` lines.

    A search for line starts of ``+``, ``-`` and ``%``, so no Python runs per data line (data lines start with a space,
    comments with ``*``).
    """
    out, current, start = {}, None, 0
    end = data.find(b"\n%=ENDTRO")
    data_end = end if end >= 0 else len(data)
    marks = [m.start() + 1 for m in _MARK.finditer(data, 0, data_end)]  # one pass of the C regex engine
    for h in marks:
        eol = data.find(b"\n", h)
        eol = len(data) if eol < 0 else eol
        name = data[h + 1 : eol].decode("utf-8", "replace").strip()
        if data[h : h + 1] == b"+":
            if current is not None:
                raise InputError(path, f"line {_line_at(data, h)}: block +{name} opens inside +{current}")
            current, start = name, eol + 1
        else:
            if current != name:
                raise InputError(path, f"line {_line_at(data, h)}: -{name} closes a block that is not open")
            out[current] = (start, h)
            current = None
    if current is not None:
        raise InputError(path, f"block +{current} is not closed")
    return _Text(data, out)


def _description(rows: list[tuple[int, str]]) -> dict[str, str]:
    desc = {}
    for _, line in rows:
        text = line.strip()
        key = next((k for k in _KEYWORDS if text.startswith(k)), None)
        if key is not None:
            desc[key] = text[len(key) :].strip()
    return desc


def _columns(desc: dict, version: str, path: Path) -> tuple[list[str], list[float]]:
    """Return the solution's parameter names and the factor each value is in (value = SI x factor)."""
    if "TROPO PARAMETER NAMES" in desc:
        names = desc["TROPO PARAMETER NAMES"].split()
        units = desc.get("TROPO PARAMETER UNITS", "").split()
        if len(units) != len(names):
            raise InputError(
                path,
                f"TROP/DESCRIPTION: {len(names)} TROPO PARAMETER NAMES but {len(units)} TROPO PARAMETER UNITS; "
                "the units of the columns must be stated",
            )
        try:
            factors = [float(u) for u in units]
        except ValueError as exc:
            raise InputError(path, f"TROP/DESCRIPTION: TROPO PARAMETER UNITS {units} are not numbers") from exc
        return names, factors
    if "SOLUTION_FIELDS_1" in desc:
        names = desc["SOLUTION_FIELDS_1"].split()
        return names, [1e3 if n in ("TROTOT", "STDEV", "STDDEV", "TRODRY", "TROWET") else 1.0 for n in names]
    raise InputError(
        path,
        f"SINEX_TRO {version}: TROP/DESCRIPTION names no solution columns (TROPO PARAMETER NAMES in 2.00, "
        "SOLUTION_FIELDS_1 in 1.00); the columns are not guessed",
    )


def _header(first: str, path: Path) -> tuple[str, tuple]:
    if not first.startswith("%=TRO"):
        raise InputError(path, "not a troposphere SINEX file: the first line must start with '%=TRO'")
    parts = first.split()
    version = parts[1] if len(parts) > 1 else ""
    if version not in ("0.01", "1.00", "2.00"):
        raise InputError(path, f"line 1: SINEX_TRO version {version!r}; 1.00 and 2.00 are read")
    try:
        ep = [[int(v) for v in parts[k].split(":")] for k in (5, 6)]
        t = sinex_epochs(*(np.array(c) for c in zip(*ep)), path, np.array([1, 1]))
        interval = (t[0], t[1])
    except (IndexError, ValueError):
        interval = (None, None)
    return version, interval


def _data_lines(block: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Offsets of the data lines of a block (those starting with a space, not blank), and of its newlines."""
    buf = np.frombuffer(block, dtype=np.uint8)
    newlines = np.flatnonzero(buf == 10)
    starts = np.r_[0, newlines + 1]
    starts = starts[starts < buf.size]
    nxt = np.r_[starts[1:] - 1, buf.size]
    keep = (buf[starts] == 32) & (nxt - starts > 1)
    return starts[keep], newlines


def _unique(names: list[str]) -> list[str]:
    """Column names for the table: a repeated name (the STDEV after each parameter) gets its position."""
    return [n if names.count(n) == 1 else f"{n}.{k}" for k, n in enumerate(names)]


def _dtypes(names: list[str]) -> dict[str, object]:
    """Return the solution table's columns in their order on the line, with their types."""
    return {"site": "category", "year": np.int64, "doy": np.int64, "sec": np.int64} | dict.fromkeys(
        _unique(names), np.float64
    )


def _solution_table(block: bytes, first: int, names: list[str], path: Path) -> pd.DataFrame:
    """Read the block by a whitespace :func:`pandas.read_csv` (comments and blank lines skipped).

    The table has ``site`` (categorical), ``year``, ``doy``, ``sec`` and the parameters (floats).
    """
    dtypes = _dtypes(names)
    try:
        return pd.read_csv(
            io.BytesIO(block.replace(b":", b" ")),
            sep=r"\s+",
            header=None,
            names=list(dtypes),
            comment="*",
            dtype=dtypes,
        )
    except (ValueError, pd.errors.ParserError) as exc:
        raise _solution_error(block, *_numbered(block, first), names, path, exc) from None


def solution_block(sx: _Text, names: list[str], path: Path) -> tuple[pd.DataFrame, np.ndarray]:
    """``TROP/SOLUTION`` read with the parameter ``names`` (which hold ``TROTOT``).

    The table (:func:`_unique` column names after ``site``, ``year``, ``doy``, ``sec``) and each row's line number in
    the file; a malformed line, or one without an epoch or ``TROTOT``, is an error naming it. The block is read by its
    fixed columns when every line has them (:func:`~tropobound.io.fixed_width.read_fixed_width`), else by
    :func:`_solution_table`.
    """
    a, b = sx.blocks["TROP/SOLUTION"]
    block, first = sx.data[a:b], sx.line_of(a)
    df = read_fixed_width(block, _dtypes(names), separators=b":")  # None unless every line is a data line
    if df is not None and not df[["TROTOT"]].isna().any(axis=None):
        return df, first + np.arange(len(df))
    df = _solution_table(block, first, names, path)
    n = block.count(b"\n")
    simple = block[:1] == b" " and block.count(b"\n ") == n - 1  # every line starts as a data line does
    numbers = first + np.arange(n) if simple else _numbered(block, first)[1]
    if simple and len(df) != n:  # a line of blanks is no row: number the data lines one by one
        numbers = _numbered(block, first)[1]
    if len(df) != numbers.size or df[["year", "doy", "sec", "TROTOT"]].isna().any(axis=None):
        raise _solution_error(block, *_numbered(block, first), names, path, None)
    return df, numbers


def _numbered(block: bytes, first: int) -> tuple[np.ndarray, np.ndarray]:
    """Offsets of the block's data lines and their line numbers in the file (the block's first line ``first``)."""
    offsets, newlines = _data_lines(block)
    return offsets, first + np.searchsorted(newlines, offsets)


def _solution(sx: _Text, names: list[str], factors: list[float], path: Path) -> tuple[pd.DataFrame, dict]:
    """``TROP/SOLUTION`` read (:func:`solution_block`) and checked: station ids, epochs, the delay in mm."""
    if "TROTOT" not in names:
        raise InputError(path, f"the solution's parameters ({' '.join(names)}) have no TROTOT (zenith total delay)")
    df, numbers = solution_block(sx, names, path)
    unique = _unique(names)
    code = df["site"].cat.rename_categories([str(c).upper() for c in df["site"].cat.categories])
    ids = _site_ids(code, pd.Series(numbers), path)  # before anything else: an id is checked before it is used
    t = sinex_epochs(df["year"].to_numpy(), df["doy"].to_numpy(), df["sec"].to_numpy(), path, numbers)
    i = names.index("TROTOT")
    ztd_mm = df["TROTOT"].to_numpy(float) * (1e3 / factors[i])
    has_sd = i + 1 < len(names) and names[i + 1] in ("STDDEV", "STDEV")
    sd = df[unique[i + 1]].to_numpy(float) * (1e3 / factors[i + 1]) if has_sd else np.nan
    out = pd.DataFrame({"station": code.map(ids), "code": code, "time": t, "ztd_mm": ztd_mm, "ztd_std_mm": sd})
    return out.assign(line=numbers), ids


def _solution_error(block: bytes, offsets, numbers, names: list[str], path: Path, exc) -> InputError:
    """Return the first malformed solution line, found line by line (only once something is wrong)."""
    for off, no in zip(offsets, numbers):
        eol = block.find(b"\n", off)
        parts = block[off : eol if eol >= 0 else None].decode("utf-8", "replace").replace(":", " ").split()
        site = parts[0] if parts else None
        if len(parts) > 4 + len(names):
            return InputError(path, f"line {no}: more values than the {len(names)} parameters described", station=site)
        try:
            [int(v) for v in parts[1:4]]
            float(parts[4 + names.index("TROTOT")])
            [float(v) for v in parts[4:]]
        except (ValueError, IndexError):
            return InputError(
                path,
                f"line {no}: a missing or non-numeric epoch or value ({len(names)} parameters described: "
                f"{' '.join(names)})",
                station=site,
            )
    return InputError(path, f"TROP/SOLUTION could not be read ({exc})")


def _site_ids(codes: pd.Series, lines: pd.Series, path: Path) -> dict[str, str]:
    """Long site code -> 4-character station id; two codes on one id are an error naming both."""
    out, seen = {}, {}
    cat = pd.Categorical(codes)
    present = np.unique(cat.codes[cat.codes >= 0])
    at = np.full(len(cat.categories), np.iinfo(np.int64).max)
    np.minimum.at(at, cat.codes, np.asarray(lines, np.int64))
    first = dict(zip(cat.categories[present], at[present]))
    for code in sorted(first):
        sid = check_id(code[:4].upper(), f"{path}: line {int(first[code])}")
        if sid in seen and seen[sid] != code:
            raise InputError(path, f"site codes {seen[sid]} and {code} both give station id {sid}", station=sid)
        seen[sid] = code
        out[code] = sid
    return out


def _coordinates(sx: _Text, path: Path, version: str) -> pd.DataFrame:
    """Per site code: latitude, longitude, height from Cartesian coordinates, else from SITE/ID; and its name."""
    rows = {}
    for name in ("TROP/STA_COORDINATES", "SITE/COORDINATES"):
        for no, line in sx.rows(name):
            parts = line.split()
            try:
                code = parts[0].upper()
                xyz = [float(v) for v in (parts[6:9] if name == "SITE/COORDINATES" else parts[4:7])]
            except (IndexError, ValueError) as exc:
                raise InputError(path, f"line {no}: bad {name} line") from exc
            r = float(np.linalg.norm(xyz))
            if not 6.2e6 < r < 6.5e6:
                raise InputError(
                    path,
                    f"line {no}: {name} X, Y, Z = {xyz} m lie {r / 1e3:.0f} km from the geocentre, not on the Earth",
                    station=code,
                )
            lat, lon, h = ecef_to_geodetic(*xyz)
            rows[code] = {"lat_deg": lat, "lon_deg": lon, "height_m": h, "name": ""}
    for code, pos in site_ids(sx, path, dms=version != "2.00").items():
        if code not in rows:
            rows[code] = pos
        else:
            rows[code]["name"] = pos["name"]
    return pd.DataFrame.from_dict(rows, orient="index", columns=["lat_deg", "lon_deg", "height_m", "name"])


def site_ids(sx: _Text, path: Path, dms: bool) -> dict[str, dict]:
    """``SITE/ID`` approximate positions per site code.

    ``lat_deg``, ``lon_deg`` (-180..180), ``height_m`` and the description (``name``). SINEX 1.00 gives longitude and
    latitude as degrees, minutes, seconds then the height (``dms``); SINEX_TRO 2.00 as decimal longitude, latitude,
    ellipsoidal and sea-level heights.
    """
    rows = {}
    for no, line in sx.rows("SITE/ID"):
        parts = line.split()
        code = parts[0].upper() if parts else ""
        try:
            if dms:
                lon_d, lon_m, lon_s, lat_d, lat_m, lat_s, h = (float(v) for v in parts[-7:])
                # the sign is the degrees' (-0 for a place within a degree south or west: copysign keeps it)
                lat = np.copysign(abs(lat_d) + lat_m / 60 + lat_s / 3600, lat_d)
                lon = np.copysign(abs(lon_d) + lon_m / 60 + lon_s / 3600, lon_d)
            else:
                lon, lat, h = (float(v) for v in parts[-4:-1])
        except (IndexError, ValueError) as exc:
            layout = "degrees, minutes, seconds" if dms else "longitude, latitude, height"
            raise InputError(path, f"line {no}: bad SITE/ID line ({layout} expected)") from exc
        if not (-90 <= lat <= 90 and -360 <= lon <= 360 and -500 < h < 9000):
            raise InputError(path, f"line {no}: SITE/ID position {lat}, {lon}, {h} m is not on the Earth", station=code)
        desc = " ".join(parts[4 : -(7 if dms else 4)])
        rows[code] = {"lat_deg": float(lat), "lon_deg": (float(lon) + 180) % 360 - 180, "height_m": h, "name": desc}
    return rows


def read_sinex_tro(path: str | os.PathLike) -> SinexTro:
    """Read one troposphere SINEX file (1.00 or 2.00, optionally gzipped) by its own description.

    Raises
    ------
    InputError
        A missing header or block, an unclosed block, columns not described,
        no ``TROTOT``, a malformed line or epoch, coordinates off the Earth, a
        site without coordinates, or two site codes on one station id; the
        message names the file, the line and the site.
    """
    path = Path(path)
    data = _read_bytes(path)
    eol = data.find(b"\n")
    version, interval = _header(data[: eol if eol >= 0 else None].decode("utf-8", "replace"), path)
    sx = sinex_blocks(data, path)
    if "TROP/SOLUTION" not in sx.blocks:
        raise InputError(path, "no TROP/SOLUTION block")
    desc = _description(sx.rows("TROP/DESCRIPTION"))
    names, factors = _columns(desc, version, path)
    sol, ids = _solution(sx, names, factors, path)
    coords = _coordinates(sx, path, version)
    missing = sorted(set(sol["code"].unique()) - set(coords.index))
    if missing:
        raise InputError(
            path,
            "solution for a site without coordinates (no SITE/COORDINATES, TROP/STA_COORDINATES or SITE/ID line)",
            station=", ".join(missing),
        )
    coords = coords.loc[list(ids)].assign(site_code=list(ids)).set_axis([ids[c] for c in ids])
    sampling = next(
        (desc[k] for k in ("TROPO SAMPLING INTERVAL", "SAMPLING TROP", "SAMPLING INTERVAL") if k in desc), None
    )
    step = float(sampling.split()[0]) if sampling else None
    return SinexTro(path, version, sol.drop(columns="code"), coords, interval, step, desc)


def is_sinex(path: str | os.PathLike) -> bool:
    """Troposphere SINEX by name: ``.TRO`` or ``.tro``, optionally gzipped."""
    name = Path(path).name.lower()
    return name.endswith(".tro") or name.endswith(".tro.gz")


#: The blocks that list a file's sites before its solution.
_SITE_BLOCKS = ("SITE/ID", "SITE/COORDINATES", "TROP/STA_COORDINATES")


def _head_bytes(path: Path, marker: bytes = b"\n+TROP/SOLUTION", chunk: int = 1 << 16) -> bytes:
    """Return the file's text up to ``marker`` (all of it when absent), read in chunks (gzipped or not)."""
    opener = gzip.open if path.suffix.lower() == ".gz" else open
    out = bytearray()
    try:
        with opener(path, "rb") as fh:
            while block := fh.read(chunk):
                out += block
                at = out.find(marker, max(0, len(out) - len(block) - len(marker)))
                if at >= 0:
                    return bytes(out[: at + 1])
    except (OSError, EOFError, zlib.error) as exc:
        raise InputError(path, f"cannot be read ({type(exc).__name__}: {exc})") from exc
    return bytes(out)


def sinex_site_codes(path: str | os.PathLike) -> tuple[dict[str, int], tuple]:
    """Return the site codes a SINEX file lists before its solution, and its header's interval.

    The solution is not read (for planning: a few kilobytes of a file of megabytes).

    The codes are those of ``SITE/ID``, ``SITE/COORDINATES`` and ``TROP/STA_COORDINATES``: every site of the
    solution is in one of them, since :func:`read_sinex_tro` refuses a solution for a site without
    coordinates. Each code comes with the number of the first line that lists it; none means none of
    these blocks is there (the file must then be read whole).
    """
    path = Path(path)
    data = _head_bytes(path)
    eol = data.find(b"\n")
    _version, interval = _header(data[: eol if eol >= 0 else None].decode("utf-8", "replace"), path)
    sx = sinex_blocks(data, path)
    codes: dict[str, int] = {}
    for name in _SITE_BLOCKS:
        for no, line in sx.rows(name):
            codes.setdefault(line.split()[0].upper(), no)
    return dict(sorted(codes.items())), interval


def resolve_duplicates(tables: list[pd.DataFrame]) -> tuple[pd.DataFrame, pd.Series]:
    """One estimate per station and epoch from several files.

    The file whose solution interval is centred nearest the epoch wins (ties, as an epoch at midnight between two daily
    files: the later file, whose interval it starts); values that agree collapse the same way.

    Each table's ``centre`` column gives the centre of the file each row comes from (per row, so that the
    daily members of an archive count as files; NaT or no column: no centre, ranked last). A ``file_no``
    column gives each row's file's place in the run's sorted list of files (else the table's place in
    ``tables``): of files equally near and equally late, the later in that list wins. Returns the
    kept rows without these columns and, per station, how many rows of other files were dropped
    (``duplicate_file``).
    """
    if not tables:
        return pd.DataFrame(columns=["station", "time", "ztd_mm", "ztd_std_mm"]), pd.Series(dtype=np.int64)
    df = pd.concat([t.assign(_table=k) for k, t in enumerate(tables)], ignore_index=True)
    order, in_dup = _same_station_and_epoch(df)
    keep = ~in_dup
    if in_dup.any():  # only the rows another file repeats are ranked
        dups = df[in_dup]
        ranked = dups.assign(**_ranks(dups)).sort_values(["station", "time", "_dist", "_file", "_later"], kind="stable")
        first = ~ranked.duplicated(["station", "time"], keep="first")
        keep[df.index.get_indexer(ranked.index[first.to_numpy()])] = True
        dropped = ranked.loc[~first, "station"].value_counts()
    else:
        dropped = pd.Series(0, index=pd.Index(df["station"].unique()), dtype=np.int64)
    drop = ["_table"] + [c for c in ("centre", "file_no") if c in df]
    return df.take(order[keep[order]]).drop(columns=drop).reset_index(drop=True), dropped


def _same_station_and_epoch(df: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Return the rows' order by station and epoch, and which rows share their station and epoch with another."""
    code = pd.Categorical(df["station"]).codes.astype(np.int64)
    t = df["time"].to_numpy("datetime64[ns]").view(np.int64)
    order = np.lexsort((t, code))
    code, t = code[order], t[order]
    same = (code[1:] == code[:-1]) & (t[1:] == t[:-1])
    in_dup = np.zeros(len(df), bool)
    in_dup[order[1:][same]] = in_dup[order[:-1][same]] = True
    return order, in_dup


def _ranks(rows: pd.DataFrame) -> dict[str, np.ndarray]:
    """Sort keys of repeated rows.

    Distance of the epoch from its file's centre, the file's place (later first), the centre (later first).
    """
    centre = rows["centre"].to_numpy("datetime64[ns]") if "centre" in rows else np.full(len(rows), np.datetime64("NaT"))
    dist = np.abs((rows["time"].to_numpy() - centre) / np.timedelta64(1, "s"))
    later = np.where(np.isnat(centre), 0, -centre.astype(np.int64))
    place = rows["file_no"].to_numpy(np.int64) if "file_no" in rows else rows["_table"].to_numpy(np.int64)
    return {"_dist": np.where(np.isnan(dist), np.inf, dist), "_file": -place, "_later": later}
