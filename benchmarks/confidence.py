"""Coverage and cost of `psd.confidence`: how often a segment's Eq. 13 estimate (or its upper limit) lies below
the truth it estimates, and what the FOGM bound's sigma pays for it.

The default synthetic fleet made stationary (no seasonal modulation, no storm: every segment's truth is
exact) is estimated once with the workflow's prewhitened Eq. 13. Each segment's truth is the station's
generating FOGM + white ACF seen through the Langel window (what Eq. 13 estimates). Per confidence
level it prints, over the frequencies more than half a bandwidth from 0 Hz and Nyquist:
- `below`: the fraction of (segment, frequency) where the limit lies below the truth (nominal 1 - p);
- `segments_ok`: the fraction of segments whose limit clears the truth at every such frequency;
- `env_ok`: the fraction of frequencies where the fleet envelope clears the true envelope;
- `bound_ok`: the fraction of all frequencies where the FOGM bound fitted to the envelope clears the true
  envelope (the guarantee's premise), and `min dB` its smallest margin over it;
- `sigma/truth`: the fitted FOGM sigma against the one fitted to the true windowed envelope.

Run:  .venv/bin/python benchmarks/confidence.py [--stations 100] [--seed 2018]
"""

from __future__ import annotations

import argparse

import numpy as np

from tropobound.io.residuals import validate_residuals
from tropobound.noise.bound import fit_fogm
from tropobound.noise.models import FOGM
from tropobound.spectral.confidence import lag_window_bandwidth, segment_upper_limits
from tropobound.spectral.psd import max_lag_samples, psd_from_acf
from tropobound.stages.spectra import SpectralParams, batch_spectra
from tropobound.synthetic.fleet import generate_fleet

T1, T2, DT = 18 * 3600.0, 36 * 3600.0, 300.0
TAUS = np.geomspace(600, 1e6, 200)
LEVELS = (0.0, 0.5, 0.9, 0.95, 0.99)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stations", type=int, default=100)
    ap.add_argument("--seed", type=int, default=2018)
    args = ap.parse_args()
    ds, truth = generate_fleet(seed=args.seed, n_stations=args.stations, seasonal_fraction=0.0, storm_station=None)
    ds = validate_residuals(ds, "synthetic", min_valid=10)
    spectra = batch_spectra(ds, SpectralParams(T1, T2), threads=2)
    K = max_lag_samples(T2, DT)
    lags = np.arange(K + 1) * DT
    est, true, pairs = [], [], []
    for sp, t in zip(spectra, truth):
        keep = sp["in_envelope"].values.astype(bool)
        R = FOGM(t.sigma_m, t.tau_s).acf(lags)
        R[0] += t.white_sigma_m**2
        S_true = psd_from_acf(R, DT, T1, T2, 4)
        est.append(sp["psd"].values[keep])
        true.append(np.broadcast_to(S_true, (int(keep.sum()), S_true.size)))
        pairs.append(sp["n_pairs"].values[keep])
    est, true, pairs = np.concatenate(est), np.concatenate(true), np.concatenate(pairs)
    f = spectra[0]["frequency"].values
    half = lag_window_bandwidth(K, DT, T1, T2) / 2
    mid = (f > half) & (f < f[-1] - half)
    ref = fit_fogm(true.max(axis=0), f, DT, tau_grid=TAUS)
    dof = segment_upper_limits(est, pairs, f, DT, T1, T2, 0.0)[0]
    print(f"{args.stations} stations, {est.shape[0]} segments, median dof {np.median(dof):.0f}")
    print(
        f"{'confidence':>10} {'below':>8} {'segments_ok':>12} {'env_ok':>7} {'bound_ok':>9} {'min dB':>7} "
        f"{'sigma cm':>9} {'sigma/truth':>12}"
    )
    for p in LEVELS:
        lim = segment_upper_limits(est, pairs, f, DT, T1, T2, p)[1]
        below = float(np.mean(lim[:, mid] < true[:, mid]))
        seg_ok = float(np.mean((lim[:, mid] >= true[:, mid]).all(axis=1)))
        env_ok = float(np.mean(lim.max(axis=0)[mid] >= true.max(axis=0)[mid]))
        b = fit_fogm(lim.max(axis=0), f, DT, tau_grid=TAUS)
        model = FOGM(b.sigma, b.tau).sampled_psd(f, DT)
        bound_ok = float(np.mean(model >= true.max(axis=0)))
        min_db = float(np.min(10 * np.log10(model / true.max(axis=0))))
        print(
            f"{p:>10g} {below:8.3f} {seg_ok:12.3f} {env_ok:7.3f} {bound_ok:9.3f} {min_db:7.2f} "
            f"{100 * b.sigma:9.3f} {b.sigma / ref.sigma:12.3f}"
        )


if __name__ == "__main__":
    main()
