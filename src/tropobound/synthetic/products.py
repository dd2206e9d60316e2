"""Synthetic troposphere products of a network, written as networks publish them (for tests and benchmarks).

:func:`network` draws a network's zenith total delays (a station-dependent
mean plus a FOGM, m) and :func:`write_sinex_tro` writes any span of it as a
SINEX_TRO 1.00 file (4-character sites, ``SOLUTION_FIELDS_1``, mm,
``YY:DOY:SSSSS``) or a 2.00 file (9-character sites, ``TROPO PARAMETER
NAMES`` in another order, stated ``UNITS`` and ``WIDTH``, ``SITE/ID`` and
``SITE/COORDINATES``, ``YYYY:DOY:SSSSS``), optionally gzipped. Nothing is
committed: the files go where the caller says (a temporary directory).
"""

from __future__ import annotations

import gzip
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.signal as ss

__all__ = [
    "Network",
    "network",
    "dms",
    "write_sinex_tro",
    "write_sinex_days",
    "write_ngl_archive",
    "write_bernese_trp",
]


@dataclass(frozen=True)
class Network:
    """Stations (9-character codes), positions (ECEF, m), epochs and zenith total delays (m)."""

    codes: list[str]
    xyz: np.ndarray  # (n, 3)
    lat_lon_h: np.ndarray  # (n, 3): deg, deg, m
    time: np.ndarray  # datetime64[ns]
    ztd_m: np.ndarray  # (n, n_time)


def network(
    n_stations: int, days: float, sample_interval_s: float, seed: int = 0, start: str = "2020-01-01"
) -> Network:
    """Simulate a network on land: ZTD 2.2-2.5 m plus a FOGM of 1-5 cm, 2-12 h, sampled every ``sample_interval_s``."""
    from tropobound.noise.models import FOGM

    rng = np.random.default_rng(seed)
    n = int(round(days * 86400 / sample_interval_s))
    lat = rng.uniform(-60, 60, n_stations)
    lon = rng.uniform(-180, 180, n_stations)
    h = rng.uniform(0, 1500, n_stations)
    a, f = 6378137.0, 1 / 298.257222101
    e2 = f * (2 - f)
    phi, lam = np.radians(lat), np.radians(lon)
    N = a / np.sqrt(1 - e2 * np.sin(phi) ** 2)
    xyz = np.stack(
        [(N + h) * np.cos(phi) * np.cos(lam), (N + h) * np.cos(phi) * np.sin(lam), (N * (1 - e2) + h) * np.sin(phi)],
        axis=1,
    )
    z = np.empty((n_stations, n))
    for i in range(n_stations):
        p, _ = FOGM(1.0, float(rng.uniform(2, 12)) * 3600).discrete(sample_interval_s)
        s = float(rng.uniform(0.01, 0.05))
        drive = rng.standard_normal(n) * s * np.sqrt(1 - p**2)
        z[i] = 2.2 + 0.3 * rng.random() - h[i] * 2.3e-4 + ss.lfilter([1.0], [1.0, -p], drive)
    time = np.datetime64(start, "ns") + (np.arange(n) * sample_interval_s * 1e9).astype("timedelta64[ns]")
    codes = [f"S{i:03d}00XYZ"[:9] if i < 1000 else f"{i:04d}00XYZ" for i in range(n_stations)]
    return Network(codes, xyz, np.stack([lat, lon, h], axis=1), time, z)


def _epochs(t: np.ndarray, four_digit: bool) -> np.ndarray:
    ts = pd.DatetimeIndex(t)
    year = ts.year.to_numpy() if four_digit else ts.year.to_numpy() % 100
    sec = (ts.hour * 3600 + ts.minute * 60 + ts.second).to_numpy()
    width = 4 if four_digit else 2
    return np.char.add(
        np.char.add(np.char.zfill(year.astype(str), width), ":"),
        np.char.add(
            np.char.add(np.char.zfill(ts.day_of_year.to_numpy().astype(str), 3), ":"), np.char.zfill(sec.astype(str), 5)
        ),
    )


def _sinex_epoch(t: np.datetime64, four_digit: bool) -> str:
    return str(_epochs(np.array([t]), four_digit)[0])


def write_sinex_tro(
    path: str | os.PathLike,
    net: Network,
    *,
    version: str = "2.00",
    span: slice = slice(None),
    stations: list[int] | None = None,
    ztd_unit: str = "mm",
    sample_interval_s: float = 300.0,
) -> Path:
    """Write epochs ``span`` of stations ``stations`` (default all) of ``net`` as one SINEX_TRO file.

    ``version`` ``"1.00"``: ``SOLUTION_FIELDS_1 TROTOT STDEV`` in mm, 4-character sites,
    ``TROP/STA_COORDINATES``, two-digit years. ``"2.00"``: ``TROPO PARAMETER NAMES TGNTOT STDDEV TROTOT
    STDDEV`` (the delay not first), units ``1e+03`` (mm) or ``1`` (m) by ``ztd_unit``, 9-character
    sites, ``SITE/ID`` and ``SITE/COORDINATES``, four-digit years. A name ending in ``.gz`` is gzipped.
    """
    path = Path(path)
    idx = list(range(len(net.codes))) if stations is None else list(stations)
    t = net.time[span]
    v2 = version == "2.00"
    start, end = _sinex_epoch(t[0], v2), _sinex_epoch(t[-1] + np.timedelta64(int(sample_interval_s), "s"), v2)
    out = io.StringIO()
    out.write(f"%=TRO {version} TBD {start} TBD {start} {end} P MIX\n+TROP/DESCRIPTION\n")
    scale = 1e3 if (ztd_unit == "mm" or not v2) else 1.0
    if v2:
        unit = "1e+03" if scale == 1e3 else "1"
        out.write(f" TROPO SAMPLING INTERVAL       {int(sample_interval_s)}\n")
        out.write(" TROPO PARAMETER NAMES         TGNTOT STDDEV TROTOT STDDEV\n")
        out.write(f" TROPO PARAMETER UNITS         1e+03 1e+03 {unit} {unit}\n")
        out.write(" TROPO PARAMETER WIDTH         7 6 9 7\n-TROP/DESCRIPTION\n+SITE/ID\n")
        for i in idx:
            lat, lon, h = net.lat_lon_h[i]
            out.write(
                f" {net.codes[i]} A 00000M000 P synthetic station {i:<5d} {lon:10.6f} {lat:10.6f} {h:9.3f} {h:9.3f}\n"
            )
        out.write("-SITE/ID\n+SITE/COORDINATES\n")
        for i in idx:
            x, y, z = net.xyz[i]
            out.write(f" {net.codes[i]} A    1 P {start} {end} {x:12.3f} {y:12.3f} {z:12.3f} IGS14 TBD\n")
        out.write("-SITE/COORDINATES\n")
    else:
        out.write(f" SAMPLING TROP                 {int(sample_interval_s)}\n")
        out.write(" SOLUTION_FIELDS_1             TROTOT STDEV\n-TROP/DESCRIPTION\n+TROP/STA_COORDINATES\n")
        for i in idx:
            x, y, z = net.xyz[i]
            out.write(f" {net.codes[i][:4]}  A    1 P {x:12.3f} {y:12.3f} {z:12.3f} IGS14 TBD\n")
        out.write("-TROP/STA_COORDINATES\n")
    out.write("+TROP/SOLUTION\n")
    ep = _epochs(t, v2)
    fmt = "%.4f" if scale == 1.0 else "%.1f"
    for i in idx:
        site = net.codes[i] if v2 else net.codes[i][:4]
        head = np.char.add(f" {site} ", ep)
        if v2:
            head = np.char.add(head, " 0.12 0.05")
        vals = np.char.add(np.char.add(" ", np.char.mod(fmt, net.ztd_m[i, span] * scale)), " " + fmt % (1.5e-3 * scale))
        out.write("\n".join(np.char.add(head, vals).tolist()) + "\n")
    body = out.getvalue() + "-TROP/SOLUTION\n%=ENDTRO\n"
    data = body.encode()
    path.write_bytes(gzip.compress(data) if path.suffix == ".gz" else data)
    return path


def _fixed_rows(codes: np.ndarray, epochs: np.ndarray, ztd_m: np.ndarray) -> bytes:
    """Build the SINEX_TRO 2.00 solution lines of every station and epoch as a fixed-width byte array.

    Lines ``" CODE YYYY:DOY:SSSSS 0.12 0.05 2345.6 1.5"``, the delay in mm to 0.1 mm (1000.0 to 9999.9).
    """
    n, m = ztd_m.shape
    tenths = np.round(ztd_m * 1e4).astype(np.int64)
    if tenths.min() < 10000 or tenths.max() > 99999:
        raise ValueError("the fixed-width writer takes zenith delays of 1.0 to 9.9999 m")
    row = np.zeros((n, m, 47), np.uint8)
    row[:, :, 0] = row[:, :, 10] = ord(" ")
    row[:, :, 1:10] = np.frombuffer(codes.astype("S9").tobytes(), np.uint8).reshape(n, 1, 9)
    row[:, :, 11:25] = np.frombuffer(epochs.astype("S14").tobytes(), np.uint8).reshape(1, m, 14)
    row[:, :, 25:36] = np.frombuffer(b" 0.12 0.05 ", np.uint8)
    for k, place in enumerate((10000, 1000, 100, 10)):
        row[:, :, 36 + k] = ord("0") + (tenths // place) % 10
    row[:, :, 40] = ord(".")
    row[:, :, 41] = ord("0") + tenths % 10
    row[:, :, 42:47] = np.frombuffer(b" 1.5\n", np.uint8)
    return row.tobytes()


def write_sinex_days(directory: str | os.PathLike, net: Network, *, compresslevel: int = 1) -> list[Path]:
    """Write every whole day of ``net`` as one gzipped SINEX_TRO 2.00 daily file of all its stations.

    Files ``NETYYYYDDD.TRO.gz``, 5-minute epochs, the layout of :func:`write_sinex_tro`, the solution lines built as
    fixed-width bytes (:func:`_fixed_rows`), for benchmarks at network scale.
    """
    ts = pd.DatetimeIndex(net.time)
    step = int((net.time[1] - net.time[0]) / np.timedelta64(1, "s"))
    per_day = 86400 // step
    codes = np.array(net.codes)
    sites = "".join(
        f" {c} A 00000M000 P synthetic station {i:<5d} {lon:10.6f} {lat:10.6f} {h:9.3f} {h:9.3f}\n"
        for i, (c, (lat, lon, h)) in enumerate(zip(net.codes, net.lat_lon_h))
    )
    out = []
    for start in range(0, net.time.size - per_day + 1, per_day):
        t = net.time[start : start + per_day]
        a, b = _sinex_epoch(t[0], True), _sinex_epoch(t[-1] + np.timedelta64(step, "s"), True)
        head = (
            f"%=TRO 2.00 TBD {a} TBD {a} {b} P MIX\n+TROP/DESCRIPTION\n TROPO SAMPLING INTERVAL       {step}\n"
            " TROPO PARAMETER NAMES         TGNTOT STDDEV TROTOT STDDEV\n"
            " TROPO PARAMETER UNITS         1e+03 1e+03 1e+03 1e+03\n"
            " TROPO PARAMETER WIDTH         7 6 9 7\n-TROP/DESCRIPTION\n"
            f"+SITE/ID\n{sites}-SITE/ID\n+TROP/SOLUTION\n"
        )
        body = _fixed_rows(codes, _epochs(t, True), net.ztd_m[:, start : start + per_day])
        path = Path(directory) / f"NET{ts[start].year}{ts[start].day_of_year:03d}.TRO.gz"
        data = head.encode() + body + b"-TROP/SOLUTION\n%=ENDTRO\n"
        path.write_bytes(gzip.compress(data, compresslevel=compresslevel))
        out.append(path)
    return out


def dms(x: float) -> str:
    """Degrees as SINEX 1.00's ``SITE/ID`` writes them.

    Degrees, minutes, seconds, the sign on the degrees (``-0`` within a degree south or west).
    """
    a = abs(x)
    d, m = int(a), int((a - int(a)) * 60)
    sec = (a - d - m / 60) * 3600
    return f"{('-' if x < 0 else '') + str(d):>4} {m:2d} {sec:7.4f}"


def write_ngl_archive(directory: str | os.PathLike, net: Network, station: int, year: int) -> Path:
    """Station ``station``'s epochs of ``year`` as NGL distributes them.

    ``SITE.YYYY.trop.zip`` of daily ``SITE.YYYY.DDD.trop.gz`` SINEX files, columns named by the solution's ``*SITE``
    header line (TROTOT, TRWET, the gradients, WVAPOR, MTEMP, each with ``_SIG``; mm and K), a ``TROP/DESCRIPTION``
    naming other fields (as NGL's do), ``SITE/ID`` in degrees, minutes, seconds, and NGL's interchanged gradient
    columns.
    """
    import zipfile

    site = net.codes[station][:4]
    ts = pd.DatetimeIndex(net.time)
    out = Path(directory) / f"{site}.{year}.trop.zip"
    lat, lon, h = net.lat_lon_h[station]
    with zipfile.ZipFile(out, "w") as z:
        for doy in sorted(set(ts[ts.year == year].day_of_year)):
            sel = np.flatnonzero((ts.year == year) & (ts.day_of_year == doy))
            ep = _epochs(net.time[sel], False)
            ztd = 1e3 * net.ztd_m[station, sel]
            head = (
                f"%=TRO 1.00 NGL {ep[0]} NGL {ep[0]} {ep[-1]} P MIX\n+TROP/DESCRIPTION\n"
                " SAMPLING TROP                 300\n SOLUTION_FIELDS_1             TRODRY TROWET\n-TROP/DESCRIPTION\n"
                f"+SITE/ID\n {site}  A 00000M000 P synthetic NGL station {dms(lon % 360)} {dms(lat)} {h:7.1f}\n"
                "-SITE/ID\n+TROP/SOLUTION\n"
                "*SITE ____EPOCH___ TROTOT _SIG TRWET _SIG TGNTOT _SIG TGETOT _SIG WVAPOR _SIG MTEMP _SIG\n"
            )
            # NGL's files carry the east gradient under TGNTOT and the north one under TGETOT
            rows = np.char.add(np.char.add(f" {site} ", ep), np.char.mod(" %7.1f 1.5", ztd))
            rows = np.char.add(rows, np.char.mod(" %6.1f 1.2  0.40 0.05 -0.20 0.05", ztd - 2100.0))
            rows = np.char.add(rows, np.char.mod(" %5.1f 0.3 280.0 1.0", (ztd - 2100.0) / 6.5))
            body = head + "\n".join(rows.tolist()) + "\n-TROP/SOLUTION\n%=ENDTRO\n"
            z.writestr(f"{site}.{year}.{doy:03d}.trop.gz", gzip.compress(body.encode()))
    return out


def write_bernese_trp(path: str | os.PathLike, net: Network, *, span: slice = slice(None)) -> Path:
    """Epochs ``span`` of every station as a Bernese ``.TRP`` file.

    The header and columns of the Bernese GNSS Software (name with DOMES number, flag, epoch, MOD_U, CORR_U, SIGMA_U,
    TOTAL_U, gradients; m).
    """
    t = pd.DatetimeIndex(net.time[span])
    stamp = np.array(t.strftime("%Y %m %d %H %M %S"))
    lines = [
        "SYNTHETIC: troposphere results                                  01-JAN-21 00:00",
        "-" * 133,
        " A PRIORI MODEL:  -17   MAPPING FUNCTION:    8   GRADIENT MODEL:    4   MIN. ELEVATION:    5   "
        "TABULAR INTERVAL:  3600 / 86400",
        "",
        " STATION NAME     FLG   YYYY MM DD HH MM SS   YYYY MM DD HH MM SS   MOD_U   CORR_U  SIGMA_U TOTAL_U  "
        "CORR_N  SIGMA_N  CORR_E  SIGMA_E",
        "",
    ]
    for i, code in enumerate(net.codes):
        ztd = net.ztd_m[i, span]
        mod = np.round(2.3 - net.lat_lon_h[i, 2] * 2.3e-4, 4)
        corr = np.round(ztd - mod, 5)
        name = f" {code[:4]} {10000 + i:05d}M001"
        head = f"{name:<19}A    "
        rows = np.char.add(np.char.add(head, stamp), " " * 23)
        vals = np.char.mod("%9.4f", np.full(ztd.size, mod))
        vals = np.char.add(vals, np.char.mod("%9.5f", corr))
        vals = np.char.add(vals, " 0.00110")
        vals = np.char.add(vals, np.char.mod("%8.5f", mod + corr))
        lines += np.char.add(np.char.add(rows, vals), " -0.00005 0.00007  0.00015 0.00008").tolist()
    Path(path).write_text("\n".join(lines) + "\n")
    return Path(path)


def write_examples(directory: str | os.PathLike, n_stations: int = 8, days: float = 60.0, seed: int = 2021) -> dict:
    """One synthetic network written in every product format, for the README's examples.

    ``DIR/sinex_v1/`` daily SINEX_TRO 1.00 files, ``DIR/sinex_v2/`` weekly 2.00 combinations (gzipped,
    overlapping by a day), ``DIR/ngl/`` NGL station-year archives with NGL's ``llh`` list, ``DIR/bernese/``
    weekly ``.TRP`` files with a station csv: 5-minute epochs from 2021-01-01.
    """
    root = Path(directory)
    net = network(n_stations, days, 300.0, seed=seed, start="2021-01-01")
    day = 288
    n_days = int(days)
    out = {k: root / k for k in ("sinex_v1", "sinex_v2", "ngl", "bernese")}
    for d in out.values():
        d.mkdir(parents=True, exist_ok=True)
    for k in range(n_days):
        write_sinex_tro(out["sinex_v1"] / f"NET{k:03d}.TRO", net, version="1.00", span=slice(k * day, (k + 1) * day))
    for w in range(0, n_days, 7):
        span = slice(w * day, min((w + 8) * day, n_days * day))
        write_sinex_tro(out["sinex_v2"] / f"NETW{w:03d}.TRO.gz", net, version="2.00", span=span)
        write_bernese_trp(
            out["bernese"] / f"NETW{w:03d}.TRP", net, span=slice(w * day, min((w + 7) * day, n_days * day))
        )
    for i in range(n_stations):
        write_ngl_archive(out["ngl"], net, i, 2021)
    llh = [f"{c[:4]} {lat:.6f} {lon % 360:.6f} {h:.2f}" for c, (lat, lon, h) in zip(net.codes, net.lat_lon_h)]
    (out["ngl"] / "llh.out").write_text("\n".join(llh) + "\n")
    csv = ["station,lat_deg,lon_deg,height_m"] + [
        f"{c[:4]},{a:.6f},{b:.6f},{h:.2f}" for c, (a, b, h) in zip(net.codes, net.lat_lon_h)
    ]
    (out["bernese"] / "stations.csv").write_text("\n".join(csv) + "\n")
    return out


if __name__ == "__main__":  # python -m tropobound.synthetic.products DIR
    import sys

    for kind, path in write_examples(sys.argv[1] if len(sys.argv) > 1 else "resources/products").items():
        print(f"{kind}: {path}")
