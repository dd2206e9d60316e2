"""Fleet-level steps the workflow calls: station spectra, batch envelopes, the fleet fit.

Each function takes and returns xarray objects or plain data; the workflow
scripts only read inputs, call these and write outputs.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from importlib.metadata import version as _pkg_version
from pathlib import Path

import dask
import numpy as np
import pandas as pd
import xarray as xr

from . import __version__
from .bound import BoundFit, fit_fogm
from .envelope import envelope, merge_envelopes
from .psd import PSD_CONVENTION, max_lag_samples, segment_psd
from .segment import Segment, correlation_time, whole_series

__all__ = [
    "SpectralParams",
    "station_spectra",
    "batch_spectra",
    "segments_table",
    "batch_envelope",
    "fleet_envelope",
    "fleet_model",
    "frontier_table",
    "file_sha256",
]


@dataclass(frozen=True)
class SpectralParams:
    """Parameters of the PSD stage (all times in s)."""

    T1: float
    T2: float
    estimator: str = "prewhitened"
    pad_factor: int = 4

    @classmethod
    def from_config(cls, config: dict) -> "SpectralParams":
        return cls(
            T1=float(config["window"]["T1_s"]),
            T2=float(config["window"]["T2_s"]),
            estimator=str(config["psd"]["estimator"]),
            pad_factor=int(config["psd"]["pad_factor"]),
        )

    def min_valid(self, dt: float, factor: float) -> int:
        """Fewest valid samples a station needs: ``factor`` times the lag range ``T2``."""
        return int(np.ceil(factor * max_lag_samples(self.T2, dt)))


def station_spectra(station: xr.Dataset, params: SpectralParams, segments: list[Segment] | None = None) -> xr.Dataset:
    """Segment PSDs of one station (Eq. 11-13 on each segment).

    Parameters
    ----------
    station : xarray.Dataset
        One station of a validated residual dataset (``residual`` in m on
        ``time``, scalar ``station``, ``lat``, ``lon``, ``height``).
    params : SpectralParams
    segments : list of Segment, optional
        Default: the whole record as one segment.

    Returns
    -------
    xarray.Dataset
        ``psd`` (segment, frequency), ``acf`` and ``n_pairs`` (segment, lag)
        and one row of segment metadata per segment; CF attributes.
    """
    x = station["residual"].values.astype(float)
    t = station["time"].values
    dt = float(station.attrs["sample_interval_s"])
    name = str(station["station"].values)
    segs = whole_series(x) if segments is None else segments
    spectra = []
    for seg in segs:
        try:
            spectra.append(segment_psd(x[seg.start : seg.stop], dt, params.T1, params.T2,
                                       estimator=params.estimator, pad_factor=params.pad_factor, workers=1))
        except ValueError as exc:
            raise ValueError(f"station {name}: segment [{t[seg.start]}, {t[seg.stop - 1]}]: {exc}") from exc
    f = spectra[0].frequency
    K = spectra[0].acf.size - 1
    ns = len(segs)
    seg_x = [x[s.start : s.stop] for s in segs]
    ds = xr.Dataset(
        {
            "psd": (("segment", "frequency"), np.stack([s.psd for s in spectra]),
                    {"units": "m2 Hz-1", "long_name": "segment PSD of the Langel-windowed ACF (Eq. 13)",
                     "psd_convention": PSD_CONVENTION}),
            "acf": (("segment", "lag"), np.stack([s.acf for s in spectra]),
                    {"units": "m2", "long_name": "sample autocorrelation of the segment"}),
            "n_pairs": (("segment", "lag"), np.stack([s.n_pairs for s in spectra]),
                        {"units": "1", "long_name": "valid pairs per lag"}),
            "segment_start": ("segment", t[[s.start for s in segs]], {"long_name": "first epoch of the segment"}),
            "segment_end": ("segment", t[[s.stop - 1 for s in segs]], {"long_name": "last epoch of the segment"}),
            "n_valid": ("segment", np.array([s.n_valid for s in spectra]), {"units": "1", "long_name": "valid samples"}),
            "n_samples": ("segment", np.array([s.stop - s.start for s in segs]), {"units": "1", "long_name": "epochs spanned"}),
            "std": ("segment", np.array([np.nanstd(v) for v in seg_x]), {"units": "m", "long_name": "standard deviation"}),
            "correlation_time": ("segment", np.array([correlation_time(s.acf, dt) for s in spectra]),
                                 {"units": "s", "long_name": "1/e correlation time of the sample ACF"}),
            "prewhiten_phi": ("segment", np.array([s.prewhiten_phi for s in spectra]),
                              {"units": "1", "long_name": "prewhitening coefficient (0: direct Eq. 13)"}),
            "category": ("segment", np.array([s.category for s in segs], dtype=object), {"long_name": "classification"}),
            "reason": ("segment", np.array([s.reason for s in segs], dtype=object), {"long_name": "reason for the classification"}),
            "in_envelope": ("segment", np.array([s.in_envelope for s in segs], dtype=np.int8),
                            {"units": "1", "long_name": "1 if the segment enters the envelope (not a fault)"}),
        },
        coords={
            "segment": ("segment", np.arange(ns, dtype=np.int32), {"long_name": "segment index within the station"}),
            "frequency": ("frequency", f, {"units": "Hz", "long_name": "frequency"}),
            "lag": ("lag", np.arange(K + 1) * dt, {"units": "s", "long_name": "lag"}),
            "station": ((), name, {"long_name": "station id"}),
            "lat": ((), float(station["lat"].values), {"units": "degrees_north", "standard_name": "latitude"}),
            "lon": ((), float(station["lon"].values), {"units": "degrees_east", "standard_name": "longitude"}),
            "height": ((), float(station["height"].values), {"units": "m", "long_name": "station height"}),
        },
        attrs={
            "Conventions": "CF-1.8",
            "title": f"tropobound segment PSDs of station {name}",
            "psd_convention": PSD_CONVENTION,
            "estimator": params.estimator,
            "window": "Langel (Eq. 11-12)",
            "window_T1_s": params.T1,
            "window_T2_s": params.T2,
            "sample_interval_s": dt,
            "tropobound_version": __version__,
        },
    )
    return ds


def batch_spectra(ds: xr.Dataset, params: SpectralParams, threads: int = 1) -> list[xr.Dataset]:
    """:func:`station_spectra` for every station of ``ds``, in parallel with Dask threads."""
    tasks = [dask.delayed(station_spectra)(ds.isel(station=i), params) for i in range(ds.sizes["station"])]
    return list(dask.compute(*tasks, scheduler="threads", num_workers=max(int(threads), 1)))


def segments_table(spectra: list[xr.Dataset]) -> pd.DataFrame:
    """One row per segment: station, segment, start, end, category, n_valid, std_m, tau_s, reason."""
    rows = []
    for ds in spectra:
        for k in range(ds.sizes["segment"]):
            rows.append({
                "station": str(ds["station"].values),
                "segment": int(ds["segment"].values[k]),
                "start": pd.Timestamp(ds["segment_start"].values[k]).isoformat(),
                "end": pd.Timestamp(ds["segment_end"].values[k]).isoformat(),
                "category": str(ds["category"].values[k]),
                "n_valid": int(ds["n_valid"].values[k]),
                "n_samples": int(ds["n_samples"].values[k]),
                "std_m": float(ds["std"].values[k]),
                "correlation_time_s": float(ds["correlation_time"].values[k]),
                "in_envelope": bool(ds["in_envelope"].values[k]),
                "reason": str(ds["reason"].values[k]),
            })
    return pd.DataFrame(rows)


def batch_envelope(spectra: list[xr.Dataset]) -> xr.Dataset:
    """Envelope over the non-fault segments of a batch of stations."""
    members = []
    for ds in spectra:
        keep = ds["in_envelope"].values.astype(bool)
        if keep.any():
            p = ds["psd"].isel(segment=np.flatnonzero(keep))
            p = p.assign_coords(station=("segment", [str(ds["station"].values)] * int(keep.sum())))
            members.append(p.rename(segment="member").assign_coords(segment=("member", p["segment"].values)))
    if not members:
        raise ValueError("no segment of this batch enters the envelope")
    out = envelope(xr.concat(members, dim="member", coords="different", compat="equals", join="exact"))
    out.attrs.update({k: spectra[0].attrs[k] for k in ("sample_interval_s", "window_T1_s", "window_T2_s", "estimator")})
    out.attrs["psd_convention"] = PSD_CONVENTION
    return out


def fleet_envelope(parts: list[xr.Dataset]) -> xr.Dataset:
    """Merge batch envelopes into the fleet envelope (Eq. 19)."""
    out = merge_envelopes(parts)
    out.attrs.update(parts[0].attrs)
    return out


def fleet_model(
    env: xr.Dataset, dt: float, bound_cfg: dict
) -> tuple[BoundFit, xr.Dataset]:
    """Fit the FOGM bound to the fleet envelope and add it to the envelope dataset.

    Parameters
    ----------
    env : xarray.Dataset
        From :func:`fleet_envelope`.
    dt : float
        Sample interval, s.
    bound_cfg : dict
        The ``bound`` section of the configuration.
    """
    f = env["frequency"].values
    e = env["envelope"].values
    g = bound_cfg["tau_grid"]
    taus = np.geomspace(float(g["min_s"]), float(g["max_s"]), int(g["n"]))
    fit = fit_fogm(e, f, dt, criterion=bound_cfg["tau_criterion"], tau=bound_cfg.get("tau_s"), tau_grid=taus)
    out = env.copy()
    out["bound"] = ("frequency", fit.model.sampled_psd(f, dt),
                    {"units": "m2 Hz-1", "long_name": "PSD of the bounding FOGM, sampled at the data interval",
                     "psd_convention": PSD_CONVENTION, "sigma_m": fit.sigma, "tau_s": fit.tau})
    with np.errstate(divide="ignore", invalid="ignore"):
        marg = np.where(e > 0, 10 * np.log10(out["bound"].values / e), np.inf)
    out["margin"] = ("frequency", marg, {"units": "dB", "long_name": "bound over envelope (inf where envelope <= 0)"})
    out.attrs.update({"Conventions": "CF-1.8", "title": "tropobound fleet envelope and FOGM bound",
                      "psd_convention": PSD_CONVENTION, "sample_interval_s": dt})
    return fit, out


def frontier_table(fit: BoundFit) -> pd.DataFrame:
    """The (tau, smallest sigma) frontier as a table."""
    return pd.DataFrame({"tau_s": fit.frontier_tau, "sigma_m": fit.frontier_sigma})


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def model_json(fit: BoundFit, env: xr.Dataset, dt: float, n_stations: int, n_segments: int,
               input_path: str, config: dict) -> dict:
    """The ``fleet_model.json`` record."""
    phi, q = fit.model.discrete(dt)
    i = int(np.argmin(env["margin"].values))
    # The driving station: the one setting the envelope where the bound is tightest.
    return {
        "model": "fogm",
        "sigma_m": fit.sigma,
        "tau_s": fit.tau,
        "tau_criterion": fit.criterion,
        "window_T1_s": float(config["window"]["T1_s"]),
        "window_T2_s": float(config["window"]["T2_s"]),
        "psd_convention": PSD_CONVENTION,
        "psd_units": "m2 Hz-1",
        "estimator": config["psd"]["estimator"],
        "sample_interval_s": dt,
        "frequency_band_hz": [float(env["frequency"].values[0]), float(env["frequency"].values[-1])],
        "n_frequencies": int(env.sizes["frequency"]),
        "n_stations": n_stations,
        "n_segments": n_segments,
        "min_margin_db": fit.min_margin_db,
        "min_margin_frequency_hz": fit.margin_frequency,
        "driving_station": str(env["envelope_station"].values[i]),
        "driving_segment": int(env["envelope_segment"].values[i]),
        "phi": phi,
        "q_m2": q,
        "provenance": {
            "tropobound_version": __version__,
            "numpy": _pkg_version("numpy"),
            "scipy": _pkg_version("scipy"),
            "xarray": _pkg_version("xarray"),
            "input": str(input_path),
            "input_sha256": file_sha256(input_path),
            "config": json.loads(json.dumps(config, default=str)),
        },
    }
