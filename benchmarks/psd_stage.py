"""Benchmark: the fleet PSD stage against a bare scipy.fft baseline, measured in the same run.

The stage is `tropobound.fleet_segment_psds` on the default synthetic fleet
(100 stations x 1 year at 5 min, gaps included) with 2 Dask threads: per
station the prewhitened gapped ACF, recolouring, Langel window and Eq. 13.
The baseline is the bare FFT autocorrelation of the same (zero-filled) array
to the same lags: one `scipy.fft.rfft` and `irfft` of length next_fast_len(2N)
per station, 2 workers. Prints medians of repeated runs and their ratio.

Run:  .venv/bin/python benchmarks/psd_stage.py [--repeats 5]
"""

from __future__ import annotations

import argparse

import numpy as np
from timing import bare_acf, median_time  # benchmarks/timing.py

from tropobound.io.residuals import validate_residuals
from tropobound.segmentation.segment import SegmentParams
from tropobound.spectral.psd import max_lag_samples
from tropobound.stages.spectra import SpectralParams, batch_spectra, fleet_segment_psds, segment_fleet
from tropobound.synthetic.fleet import generate_fleet


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--stations", type=int, default=100)
    args = ap.parse_args()
    ds, _ = generate_fleet(n_stations=args.stations)
    ds = validate_residuals(ds, "synthetic", min_valid=10)
    params = SpectralParams(T1=18 * 3600.0, T2=36 * 3600.0)
    K = max_lag_samples(params.T2, 300.0)
    x = np.nan_to_num(ds["residual"].values)

    def baseline():
        return bare_acf(x, workers=2, lags=K)

    def stage():
        return fleet_segment_psds(ds, params, threads=2)

    def packaged():
        return batch_spectra(ds, params, threads=2)

    seg_params = SpectralParams(T1=18 * 3600.0, T2=36 * 3600.0, segmentation=SegmentParams())

    def segmentation():
        return segment_fleet(ds, seg_params, threads=2)

    for p in (baseline, stage, packaged):  # warm-up (imports, FFT plans)
        p()
    tb = median_time(baseline, args.repeats)
    ts = median_time(stage, args.repeats)
    tp = median_time(packaged, args.repeats)
    print(f"stations={args.stations} samples/station={x.shape[1]} lags={K} repeats={args.repeats}")
    print(f"baseline scipy.fft autocorrelation: median {tb:.3f} s")
    print(f"tropobound PSD stage (fleet_segment_psds, 2 Dask threads): median {ts:.3f} s")
    print(f"ratio stage/baseline: {ts / tb:.2f} (target <= 1.5)")
    print(f"  + packaging into per-station CF datasets (batch_spectra): median {tp:.3f} s, ratio {tp / tb:.2f}")
    tg = median_time(segmentation, args.repeats)
    print(
        f"segmentation + classification of the fleet (segment_fleet, 2 Dask threads): median {tg:.3f} s, "
        f"ratio {tg / tb:.2f}"
    )


if __name__ == "__main__":
    main()
