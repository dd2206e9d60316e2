"""RTKLIB solution status files: the zenith delays a processor estimated, read back as measured delays.

``rnx2rtkp -k CONF -o SITE.pos OBS NAV`` with ``out-outstat =state`` and the zenith delay estimated
(``pos1-tropopt =est-ztd`` or ``est-ztdgrad``) writes ``SITE.pos.stat`` beside the solution. Among its records,
as RTKLIB 2.4.3 writes them (``rtkpos.c``, ``rtkoutstat``; comma-separated, one epoch a line each)::

    $POS,week,tow,stat,x,y,z,...             receiver position, ECEF, m
    $TROP,week,tow,stat,1,ztd,ztd_sd         PPP (ppp.c, pppoutstat): zenith total delay and its sd, m

``week`` and ``tow`` are GPS time (GPST, no leap seconds); ``stat`` is the solution's quality (6: PPP). A
relative (RTK) run writes ``$TROP,week,tow,stat,rcv,ztd,ztd_fixed`` for the rover (``rcv`` 1) and the base (2),
with no sd; such a file is refused (the base's delays are another station's): give each station's own PPP run.

The station is the file name before its first dot (``0759.pos.stat`` is station ``0759``), checked as every id is;
its position is the mean of the ``$POS`` records. Epochs must increase strictly: a repeat or a step back (a
backward or combined solution) is an error naming the line.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
import pandas as pd

from tropobound.errors import InputError
from tropobound.ids import check_id
from tropobound.io.sinex import ecef_to_geodetic

__all__ = ["GPS_EPOCH", "is_rtklib_stat", "read_rtklib_stat"]

#: The origin of GPS time (week 0, time of week 0).
GPS_EPOCH = np.datetime64("1980-01-06T00:00:00", "ns")
_TROP = ["week", "tow", "stat", "rcv", "ztd_m", "ztd_sd_m"]
_POS = ["week", "tow", "stat", "x", "y", "z"]


def is_rtklib_stat(path: str | os.PathLike) -> bool:
    """Whether the path is an RTKLIB solution status file by name: ``.stat`` (``rnx2rtkp -o X.pos`` writes it)."""
    return Path(path).name.lower().endswith(".stat")


def _records(lines: list[str], tag: str, names: list[str], path: Path) -> pd.DataFrame:
    """Return the ``tag`` records as a table of ``names`` (numbers) with their 1-based ``line``; named on error."""
    numbers = [k + 1 for k, ln in enumerate(lines) if ln.startswith(tag + ",")]
    if not numbers:
        return pd.DataFrame(columns=[*names, "line"])
    body = "\n".join(lines[k - 1][len(tag) + 1 :] for k in numbers)
    table = pd.read_csv(io.StringIO(body), header=None, usecols=range(len(names)), names=names, dtype=str)
    num = table.apply(pd.to_numeric, errors="coerce")
    bad = num.isna().any(axis=1).to_numpy()
    if bad.any():
        n = numbers[int(np.flatnonzero(bad)[0])]
        raise InputError(path, f"line {n}: not a {tag} record ({', '.join(names)}: numbers)")
    return num.assign(line=numbers)


def _times(week: pd.Series, tow: pd.Series) -> np.ndarray:
    ns = np.round(tow.to_numpy(float) * 1e9).astype("int64")
    return GPS_EPOCH + week.to_numpy("int64") * np.timedelta64(7 * 86400, "s") + ns.astype("timedelta64[ns]")


def _checked_order(t: np.ndarray, lines: pd.Series, path: Path, station: str) -> None:
    step = np.diff(t)
    if (step <= np.timedelta64(0, "ns")).any():
        i = int(np.flatnonzero(step <= np.timedelta64(0, "ns"))[0]) + 1
        what = "repeats the epoch of" if step[i - 1] == np.timedelta64(0, "ns") else "steps back from"
        raise InputError(
            path,
            f"line {lines.iloc[i]}: $TROP epoch {t[i]} {what} line {lines.iloc[i - 1]}: epochs must increase "
            "(a forward solution, pos1-soltype =forward)",
            station=station,
        )


def read_rtklib_stat(path: str | os.PathLike) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Read an RTKLIB solution status file's zenith delays and the station's mean position.

    Returns
    -------
    solution : pandas.DataFrame
        ``station``, ``time`` (GPST), ``ztd_mm``, ``ztd_std_mm``, ``quality`` (``stat``), ``line``.
    coords : pandas.DataFrame
        Indexed by station: ``lat_deg``, ``lon_deg``, ``height_m`` of the mean ``$POS`` (empty without one).

    Raises
    ------
    InputError
        No ``$TROP`` record (the zenith delay not estimated, or ``out-outstat`` off), a malformed record, a
        relative run's (a base receiver's records), or epochs that do not increase; naming the file, the line and
        the station.
    """
    path = Path(path)
    station = check_id(path.name.split(".", 1)[0].upper(), path)
    try:
        lines = path.read_text(encoding="ascii", errors="replace").splitlines()
    except OSError as exc:
        raise InputError(path, f"cannot be read ({type(exc).__name__}: {exc})", station=station) from exc
    trop = _records(lines, "$TROP", _TROP, path)
    if trop.empty:
        raise InputError(
            path,
            "no $TROP record: the zenith delay was not estimated (pos1-tropopt =est-ztd) or the states were not "
            "written (out-outstat =state)",
            station=station,
        )
    base = trop["rcv"] != 1
    if base.any():
        raise InputError(
            path,
            f"line {trop['line'][base].iloc[0]}: receiver {int(trop['rcv'][base].iloc[0])}'s delays, a relative "
            "(RTK) run's: its base's are another station's and it writes no sd; give each station's own PPP run",
            station=station,
        )
    t = _times(trop["week"], trop["tow"])
    _checked_order(t, trop["line"], path, station)
    solution = pd.DataFrame(
        {
            "station": station,
            "time": t,
            "ztd_mm": 1e3 * trop["ztd_m"].to_numpy(float),
            "ztd_std_mm": 1e3 * trop["ztd_sd_m"].to_numpy(float),
            "quality": trop["stat"].to_numpy("int64"),
            "line": trop["line"].to_numpy(),
        }
    )
    pos = _records(lines, "$POS", _POS, path)
    if pos.empty:
        return solution, pd.DataFrame(columns=["lat_deg", "lon_deg", "height_m"])
    lat, lon, h = ecef_to_geodetic(pos["x"].mean(), pos["y"].mean(), pos["z"].mean())
    coords = pd.DataFrame({"lat_deg": [lat], "lon_deg": [lon], "height_m": [h]}, index=[station])
    return solution, coords
