"""The fleet reduction (Eq. 19) and the FOGM bound, with the model record (rule fit_bound)."""

from __future__ import annotations

import json
from importlib.metadata import version as _pkg_version

import numpy as np
import pandas as pd
import xarray as xr

from tropobound import __version__
from tropobound.noise.bound import BoundFit, fit_fogm
from tropobound.spectral.envelope import merge_envelopes
from tropobound.spectral.psd import PSD_CONVENTION
from tropobound.stages.provenance import file_sha256

__all__ = ["fleet_envelope", "fleet_model", "frontier_table", "fleet_model_record"]


def fleet_envelope(parts: list[xr.Dataset]) -> xr.Dataset:
    """Merge batch envelopes into the fleet envelope (Eq. 19)."""
    out = merge_envelopes(parts)
    out.attrs.update(parts[0].attrs)
    return out


def fleet_model(env: xr.Dataset, dt: float, bound_cfg: dict) -> tuple[BoundFit, xr.Dataset]:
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
    out["bound"] = (
        "frequency",
        fit.model.sampled_psd(f, dt),
        {
            "units": "m2 Hz-1",
            "long_name": "PSD of the bounding FOGM, sampled at the data interval",
            "psd_convention": PSD_CONVENTION,
            "sigma_m": fit.sigma,
            "tau_s": fit.tau,
        },
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        marg = np.where(e > 0, 10 * np.log10(out["bound"].values / e), np.inf)
    out["margin"] = ("frequency", marg, {"units": "dB", "long_name": "bound over envelope (inf where envelope <= 0)"})
    out.attrs.update(
        {
            "Conventions": "CF-1.8",
            "title": "tropobound fleet envelope and FOGM bound",
            "psd_convention": PSD_CONVENTION,
            "sample_interval_s": dt,
        }
    )
    return fit, out


def frontier_table(fit: BoundFit) -> pd.DataFrame:
    """The (tau, smallest sigma) frontier as a table, with the chosen point inserted and flagged."""
    table = pd.DataFrame({"tau_s": fit.frontier_tau, "sigma_m": fit.frontier_sigma, "chosen": False})
    chosen = pd.DataFrame({"tau_s": [fit.tau], "sigma_m": [fit.sigma], "chosen": [True]})
    return pd.concat([table, chosen], ignore_index=True).sort_values("tau_s", kind="stable").reset_index(drop=True)


def fleet_model_record(
    fit: BoundFit, env: xr.Dataset, dt: float, n_stations: int, n_segments: int, input_path: str, config: dict
) -> dict:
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
