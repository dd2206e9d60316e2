"""Accuracy study: how random missing epochs inflate the FOGM bound, per PSD estimator.

Generates the default synthetic fleet made stationary (no seasonal
modulation, no storm, so that every station's truth is exact) with and
without random gaps, estimates the segment PSDs with the direct Eq. 13
estimator and with the prewhitened one, fits the FOGM bound, and compares
sigma and tau with the bound fitted to the *true* windowed PSDs of the same
stations (the tightest bound the method can give on this fleet).

Run:  .venv/bin/python benchmarks/gap_estimator.py [--stations 100] [--seeds 2018]
"""

from __future__ import annotations

import argparse

import numpy as np
import xarray as xr

from tropobound.io.residuals import validate_residuals
from tropobound.noise.bound import fit_fogm
from tropobound.noise.models import FOGM
from tropobound.spectral.psd import frequency_grid, max_lag_samples, psd_from_acf
from tropobound.stages.spectra import SpectralParams, batch_envelope, batch_spectra
from tropobound.synthetic.fleet import generate_fleet

T1, T2, DT = 18 * 3600.0, 36 * 3600.0, 300.0
TAUS = np.geomspace(600, 1e6, 200)


def true_windowed_envelope(truth) -> tuple[np.ndarray, np.ndarray]:
    K = max_lag_samples(T2, DT)
    lags = np.arange(K + 1) * DT
    f = frequency_grid(K, DT, 4)
    rows = []
    for t in truth:
        R = FOGM(t.sigma_max_m, t.tau_s).acf(lags)
        R[0] += t.white_sigma_m**2
        rows.append(psd_from_acf(R, DT, T1, T2, 4))
    return f, np.max(rows, axis=0)


def fit(ds: xr.Dataset, estimator: str):
    ds = validate_residuals(ds, "synthetic", min_valid=10)
    sp = batch_spectra(ds, SpectralParams(T1, T2, estimator, 4), threads=2)
    env = batch_envelope(sp)
    return fit_fogm(env["envelope"].values, env["frequency"].values, DT, tau_grid=TAUS)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stations", type=int, default=100)
    ap.add_argument("--seeds", type=int, nargs="+", default=[2018])
    args = ap.parse_args()
    print(
        f"{'seed':>6} {'gaps':>10} {'estimator':>12} {'sigma cm':>9} {'tau h':>7} {'sigma/truth':>12} {'tau/truth':>10}"
    )
    for seed in args.seeds:
        common = dict(seed=seed, n_stations=args.stations, seasonal_fraction=0.0, storm_station=None)
        ds_gaps, truth = generate_fleet(**common)
        ds_full, _ = generate_fleet(**common, gap_fraction_range=(0.0, 0.0), outage_fraction=0.0)
        f, env_true = true_windowed_envelope(truth)
        ref = fit_fogm(env_true, f, DT, tau_grid=TAUS)
        print(f"{seed:>6} {'truth':>10} {'-':>12} {100 * ref.sigma:9.3f} {ref.tau / 3600:7.2f} {1:12.3f} {1:10.3f}")
        for label, ds in (("none", ds_full), ("0.5-3 %", ds_gaps)):
            for est in ("direct", "prewhitened"):
                b = fit(ds, est)
                print(
                    f"{seed:>6} {label:>10} {est:>12} {100 * b.sigma:9.3f} {b.tau / 3600:7.2f} "
                    f"{b.sigma / ref.sigma:12.3f} {b.tau / ref.tau:10.3f}"
                )


if __name__ == "__main__":
    main()
