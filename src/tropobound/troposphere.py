"""Zenith tropospheric delay models: RTCA DO-229 (MOPS), GPT2w, Saastamoinen and Askne-Nordius.

The residuals of the paper (Section 5.1.2) are measured zenith total delays
(ZTD) minus a model. All delays are in metres, pressures in hPa,
temperatures in K unless stated, heights in m, latitudes and longitudes in
degrees. Functions broadcast over numpy arrays (e.g. one value per epoch).
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import numpy as np
import numpy.typing as npt

__all__ = ["mops_table", "mops_zenith", "saastamoinen_zhd", "askne_nordius_zwd", "GPT2w", "met_zwd"]

# MOPS constants (RTCA DO-229, Appendix A.4.2.4)
K1 = 77.604  # K/mbar
K2 = 382000.0  # K^2/mbar
RD = 287.054  # J/(kg K)
GM = 9.784  # m/s^2
G = 9.80665  # m/s^2


@functools.cache
def _mops_table() -> np.ndarray:
    path = files("tropobound").joinpath("data/mops_met_table.csv")
    return np.loadtxt(str(path), delimiter=",", skiprows=4)  # 3 comment lines and the header


def mops_table() -> np.ndarray:
    """Return the DO-229 table (copied into the package: a published standard).

    Rows ``|lat| = 15, 30, 45, 60, 75`` deg; columns lat, P0 (hPa), T0 (K),
    e0 (hPa), beta0 (K/m), lambda0, then the five seasonal amplitudes.
    """
    return _mops_table().copy()


def mops_zenith(lat: npt.ArrayLike, height: npt.ArrayLike, doy: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """MOPS (DO-229) zenith hydrostatic and wet delays, m.

    Parameters
    ----------
    lat : array_like
        Latitude, deg.
    height : array_like
        Height above mean sea level, m.
    doy : array_like
        Day of year (fractional allowed).

    Returns
    -------
    d_hyd, d_wet : numpy.ndarray
        Zenith hydrostatic and wet delays at ``height``, m.

    Notes
    -----
    Each meteorological parameter is interpolated linearly in ``|lat|``
    between 15 and 75 deg (constant outside), then
    ``xi = xi0 - dxi cos(2 pi (D - D_min)/365.25)`` with ``D_min`` 28 in the
    northern and 211 in the southern hemisphere;
    ``z_hyd = 1e-6 k1 Rd P / g_m``, ``z_wet = 1e-6 k2 Rd / (g_m (lambda+1) - beta Rd) e/T``,
    ``d_hyd = (1 - beta H/T)**(g/(Rd beta)) z_hyd``,
    ``d_wet = (1 - beta H/T)**((lambda+1) g/(Rd beta) - 1) z_wet``.
    """
    tab = _mops_table()
    lat = np.asarray(lat, dtype=float)
    H = np.asarray(height, dtype=float)
    D = np.asarray(doy, dtype=float)
    alat = np.clip(np.abs(lat), 15.0, 75.0)
    avg = [np.interp(alat, tab[:, 0], tab[:, j]) for j in range(1, 6)]
    amp = [np.interp(alat, tab[:, 0], tab[:, j]) for j in range(6, 11)]
    dmin = np.where(lat >= 0, 28.0, 211.0)
    c = np.cos(2 * np.pi * (D - dmin) / 365.25)
    P, T, e, beta, lam = (a - d * c for a, d in zip(avg, amp))
    z_hyd = 1e-6 * K1 * RD * P / GM
    z_wet = 1e-6 * K2 * RD / (GM * (lam + 1) - beta * RD) * e / T
    base = 1 - beta * H / T
    d_hyd = base ** (G / (RD * beta)) * z_hyd
    d_wet = base ** ((lam + 1) * G / (RD * beta) - 1) * z_wet
    return d_hyd, d_wet


def saastamoinen_zhd(pressure_hpa: npt.ArrayLike, lat: npt.ArrayLike, height: npt.ArrayLike) -> np.ndarray:
    """Saastamoinen (1972) zenith hydrostatic delay, m, as in Davis et al. (1985).

    ``ZHD = 0.0022768 p / (1 - 0.00266 cos(2 lat) - 0.28e-6 h)`` with ``p`` the
    surface pressure, hPa, and ``h`` the height, m.
    """
    p = np.asarray(pressure_hpa, dtype=float)
    phi = np.radians(np.asarray(lat, dtype=float))
    h = np.asarray(height, dtype=float)
    return 0.0022768 * p / (1 - 0.00266 * np.cos(2 * phi) - 0.28e-6 * h)


def askne_nordius_zwd(e_hpa: npt.ArrayLike, tm: npt.ArrayLike, lam: npt.ArrayLike) -> np.ndarray:
    """Askne & Nordius (1987) zenith wet delay, m, from water vapour pressure, mean temperature, decrease factor.

    ``ZWD = 1e-6 (k2' + k3/Tm) Rd e / (g (lambda + 1))`` with ``k2' = k2 - 0.622 k1``
    (``k1 = 77.604`` K/hPa, ``k2 = 64.79`` K/hPa, ``k3 = 377600`` K^2/hPa),
    ``Rd = 8.3143/28.965e-3`` J/(kg K), ``g = 9.80665`` m/s^2; as in GPT2w's
    companion ``asknewet`` (Boehm et al. 2015).
    """
    k1, k2, k3 = 77.604, 64.79, 377600.0
    k2p = k2 - k1 * 0.622
    rd = 8.3143 / 28.965e-3
    e = np.asarray(e_hpa, dtype=float)
    return 1e-6 * (k2p + k3 / np.asarray(tm, dtype=float)) * rd * e / ((np.asarray(lam, dtype=float) + 1) * 9.80665)


def met_zwd(
    temp_c: npt.ArrayLike, rh_percent: npt.ArrayLike, tm: npt.ArrayLike | None = None, lam: float = 3.0
) -> np.ndarray:
    """Zenith wet delay, m, from measured surface temperature and relative humidity.

    The water vapour pressure is ``e = RH/100 * e_s(T)`` with the saturation
    pressure of Magnus-Tetens over water,
    ``e_s = 6.1078 exp(17.27 T / (T + 237.3))`` hPa (T in deg C), fed to
    :func:`askne_nordius_zwd`. Without a mean temperature ``tm`` (K) the
    Bevis et al. (1992) relation ``Tm = 70.2 + 0.72 T_s`` is used; the
    decrease factor ``lam`` defaults to 3 (mid-latitude mean of GPT2w).
    """
    t = np.asarray(temp_c, dtype=float)
    es = 6.1078 * np.exp(17.27 * t / (t + 237.3))
    e = np.asarray(rh_percent, dtype=float) / 100.0 * es
    tm = 70.2 + 0.72 * (t + 273.15) if tm is None else np.asarray(tm, dtype=float)
    return askne_nordius_zwd(e, tm, lam)


@dataclass(frozen=True)
class GPT2wResult:
    """GPT2w outputs at the station: p (hPa), T (deg C), dT (deg/km), Tm (K), e (hPa), ah, aw, lambda, undu (m)."""

    p: np.ndarray
    T: np.ndarray
    dT: np.ndarray
    Tm: np.ndarray
    e: np.ndarray
    ah: np.ndarray
    aw: np.ndarray
    la: np.ndarray
    undu: np.ndarray

    def zhd(self, lat: npt.ArrayLike, height: npt.ArrayLike) -> np.ndarray:
        """Saastamoinen hydrostatic delay from GPT2w pressure, m."""
        return saastamoinen_zhd(self.p, lat, height)

    def zwd(self) -> np.ndarray:
        """Askne-Nordius wet delay from GPT2w e, Tm, lambda, m."""
        return askne_nordius_zwd(self.e, self.Tm, self.la)


class GPT2w:
    """Global Pressure and Temperature 2 wet (Boehm et al. 2015) on a 5-degree grid file.

    Parameters
    ----------
    path : path-like
        A ``gpt2_5w.grd`` grid (TU Wien format: a ``%`` header line, then 2592
        rows of lat, lon and 42 coefficients). The file is the user's; the
        package does not bundle it.

    Notes
    -----
    For each of the four grid cells around the station: the seasonal fit
    ``a0 + A1 cos(w) + B1 sin(w) + A2 cos(2w) + B2 sin(2w)`` with
    ``w = 2 pi (mjd - 51544.5)/365.25``; reduction from the cell's height to
    the station's (``h - undu - Hs``) with the virtual temperature for
    pressure, the lapse rate for temperature, ``(p/p0)**(lambda+1)`` for the
    water vapour pressure; then bilinear interpolation (nearest cell within
    2.5 deg of a pole), as TU Wien's ``gpt2_5w.m`` (time-varying case).
    """

    def __init__(self, path: str | os.PathLike):
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"GPT2w grid file {path} does not exist")
        try:
            g = np.loadtxt(path, comments="%")
        except ValueError as exc:
            raise ValueError(f"{path}: not a GPT2w grid ({exc})") from exc
        if g.shape != (2592, 44):
            raise ValueError(f"{path}: expected 2592 rows x 44 columns of a 5-degree GPT2w grid, got {g.shape}")
        self.path = path
        self._p, self._T, self._Q, self._dT = g[:, 2:7], g[:, 7:12], g[:, 12:17] / 1000, g[:, 17:22] / 1000
        self._undu, self._Hs = g[:, 22], g[:, 23]
        self._ah, self._aw = g[:, 24:29] / 1000, g[:, 29:34] / 1000
        self._la, self._Tm = g[:, 34:39], g[:, 39:44]

    @staticmethod
    def _season(c: np.ndarray, w: np.ndarray) -> np.ndarray:
        return (
            c[..., 0]
            + c[..., 1] * np.cos(w)
            + c[..., 2] * np.sin(w)
            + c[..., 3] * np.cos(2 * w)
            + c[..., 4] * np.sin(2 * w)
        )

    def __call__(self, mjd: npt.ArrayLike, lat: float, lon: float, height: float) -> GPT2wResult:
        """Values at one station, for every modified Julian date in ``mjd``.

        Parameters
        ----------
        mjd : array_like
            Modified Julian dates (fractional).
        lat, lon : float
            Degrees; ``height`` ellipsoidal, m.
        """
        w = 2 * np.pi * (np.atleast_1d(np.asarray(mjd, dtype=float)) - 51544.5) / 365.25
        plon = np.radians(lon) % (2 * np.pi)
        ppod = 90.0 - lat
        ipod = int(np.floor((ppod + 5) / 5))
        ilon = int(np.floor((np.degrees(plon) + 5) / 5))
        diffpod = (ppod - (ipod * 5 - 2.5)) / 5
        difflon = (np.degrees(plon) - (ilon * 5 - 2.5)) / 5
        ipod = min(ipod, 36)
        ilon = 1 if ilon == 73 else (72 if ilon == 0 else ilon)
        if 2.5 < ppod < 177.5:
            ipod1 = ipod + int(np.sign(diffpod))
            ilon1 = ilon + int(np.sign(difflon))
            ilon1 = 1 if ilon1 == 73 else (72 if ilon1 == 0 else ilon1)
            ix = [(ipod - 1) * 72 + ilon, (ipod1 - 1) * 72 + ilon, (ipod - 1) * 72 + ilon1, (ipod1 - 1) * 72 + ilon1]
        else:
            ix = [(ipod - 1) * 72 + ilon]
        ix = np.array(ix) - 1
        undu = self._undu[ix][:, None]
        redh = (height - undu) - self._Hs[ix][:, None]
        T0 = self._season(self._T[ix][:, None, :], w)
        p0 = self._season(self._p[ix][:, None, :], w)
        Q = self._season(self._Q[ix][:, None, :], w)
        dT = self._season(self._dT[ix][:, None, :], w)
        Tv = T0 * (1 + 0.6077 * Q)
        c = 9.80665 * 28.965e-3 / (8.3143 * Tv)
        p = p0 * np.exp(-c * redh) / 100
        T = T0 + dT * redh - 273.15
        la = self._season(self._la[ix][:, None, :], w)
        e0 = Q * p0 / (0.622 + 0.378 * Q) / 100
        e = e0 * (100 * p / p0) ** (la + 1)
        vals = {
            "p": p,
            "T": T,
            "dT": dT * 1000,
            "Tm": self._season(self._Tm[ix][:, None, :], w),
            "e": e,
            "ah": self._season(self._ah[ix][:, None, :], w),
            "aw": self._season(self._aw[ix][:, None, :], w),
            "la": la,
            "undu": np.broadcast_to(undu, p.shape),
        }
        if len(ix) == 1:
            out = {k: v[0] for k, v in vals.items()}
        else:
            dp1, dl1 = abs(diffpod), abs(difflon)
            dp2, dl2 = 1 - dp1, 1 - dl1
            out = {k: dl2 * (dp2 * v[0] + dp1 * v[1]) + dl1 * (dp2 * v[2] + dp1 * v[3]) for k, v in vals.items()}
        return GPT2wResult(**out)


MODELS = ("mops", "gpt2w", "saastamoinen_met")


def _mjd(t: np.ndarray) -> np.ndarray:
    return (t.astype("datetime64[ns]") - np.datetime64("1858-11-17T00:00:00", "ns")) / np.timedelta64(86400, "s")


def _doy(t: np.ndarray) -> np.ndarray:
    t = t.astype("datetime64[ns]")
    return 1.0 + (t - t.astype("datetime64[Y]").astype("datetime64[ns]")) / np.timedelta64(86400, "s")


def model_ztd(ds, model: str, gpt2w: GPT2w | None = None) -> np.ndarray:
    """Modelled zenith total delay, m, on ``(station, time)`` of a ZTD dataset.

    Parameters
    ----------
    ds : xarray.Dataset
        With ``time`` and per-station ``lat``, ``lon``, ``height``
        (ellipsoidal, m); ``pressure`` (hPa), ``temperature`` (deg C) and
        ``relative_humidity`` (%) for ``"saastamoinen_met"``.
    model : {"mops", "gpt2w", "saastamoinen_met"}
        ``"mops"``: DO-229 (the height above sea level is the ellipsoidal
        height minus GPT2w's geoid undulation when a grid is given, else the
        ellipsoidal height); ``"gpt2w"``: Saastamoinen hydrostatic delay from
        GPT2w pressure plus Askne-Nordius wet delay from GPT2w e, Tm, lambda;
        ``"saastamoinen_met"``: Saastamoinen from measured pressure plus
        :func:`met_zwd` from measured temperature and humidity (NaN where the
        station has no meteorology).
    gpt2w : GPT2w, optional
        Required for ``"gpt2w"``.
    """
    if model == "saastamoinen_met" and "pressure" not in ds:
        raise ValueError(
            "model 'saastamoinen_met' needs measured surface meteorology (SuomiNet files); "
            f"these delays ({ds.attrs.get('source', 'no source')}) carry none: choose mops or gpt2w"
        )
    t = ds["time"].values
    out = np.empty((ds.sizes["station"], t.size))
    for i in range(ds.sizes["station"]):
        lat, lon, h = (float(ds[c].values[i]) for c in ("lat", "lon", "height"))
        if model == "mops":
            undu = float(gpt2w(_mjd(t[:1]), lat, lon, h).undu[0]) if gpt2w is not None else 0.0
            hyd, wet = mops_zenith(lat, h - undu, _doy(t))
            out[i] = hyd + wet
        elif model == "gpt2w":
            if gpt2w is None:
                raise ValueError("model 'gpt2w' needs a GPT2w grid (config: ztd.gpt2w_grid)")
            r = gpt2w(_mjd(t), lat, lon, h)
            out[i] = r.zhd(lat, h) + r.zwd()
        elif model == "saastamoinen_met":
            p = ds["pressure"].values[i]
            out[i] = saastamoinen_zhd(p, lat, h) + met_zwd(
                ds["temperature"].values[i], ds["relative_humidity"].values[i]
            )
        else:
            raise ValueError(f"unknown tropospheric model {model!r}; choose from {MODELS}")
    return out


def ztd_residuals(ds, model: str, gpt2w: GPT2w | None = None):
    """Residuals ``ZTD - model`` (m) as a dataset following the residual input contract."""
    import xarray as xr

    scale = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}[ds["ztd"].attrs.get("units", "mm")]
    res = ds["ztd"].values * scale - model_ztd(ds, model, gpt2w)
    return xr.Dataset(
        {
            "residual": (
                ("station", "time"),
                res,
                {"units": "m", "long_name": f"ZTD minus {model} zenith delay", "model": model},
            )
        },
        coords={c: ds[c] for c in ("station", "time", "lat", "lon", "height")},
        attrs={"Conventions": "CF-1.8", "source": ds.attrs.get("source", ""), "tropospheric_model": model},
    )
