"""IMU lines that move: new units' true PSDs against a bound fitted on four units, with and without a line tolerance.

Each population is a synthetic accelerometer (white noise, a small flicker and walk) with a narrow line whose
frequency varies between units by a stated spread: uniform in ``f0 (1 +- spread)``. Four units are fitted by the
IMU stage (``tropobound.stages.imu.bound_channels``, the defaults but ``imu.bound.line_tolerance``), and 200 new
units of the same population are checked: a new unit is covered when its true PSD, seen as the spectra see it (on
the Welch grid, averaged in the same log bins), lies under the bound at every bin.

Printed per spread and tolerance: the share of new units covered (median and worst over populations), the bound's
variance per sample and its PSD at the line's frequency band against the fixed-line bound's (the price).

Run:  .venv/bin/python benchmarks/imu_tolerance.py [--populations 10]
"""

from __future__ import annotations

import argparse

import numpy as np
from timing import stamp  # benchmarks/timing.py

from tropobound.config_types import section
from tropobound.stages.imu import ImuSpectraParams, bound_channels, spectra
from tropobound.synthetic.imu import binned_truth, line_truth, synthetic_recording

RATE, HOURS = 125.0, 0.25


def binned(f0: float, params: ImuSpectraParams) -> tuple[np.ndarray, np.ndarray]:
    """A line unit's true PSD on the spectra's log bins."""
    dt, n = 1.0 / RATE, int(HOURS * 3600 * RATE)
    f, _ = params.estimate(np.zeros(n), dt)
    return binned_truth(line_truth(f0)["accel_x"], f[1:], dt, params.bins_per_decade)


def one(seed: int, spread: float, tolerance: float) -> tuple[float, float]:
    """Fit four units, check 200 new ones; return the share covered and the variance per sample."""
    rng = np.random.default_rng(seed)
    f0 = float(np.exp(rng.uniform(np.log(1.0), np.log(10.0))))
    params = ImuSpectraParams()
    fitted = f0 * (1 + rng.uniform(-spread, spread, 4))
    specs = [
        spectra(synthetic_recording(f"r{k}", 1000 * seed + k, HOURS, RATE, line_truth(g)), params)
        for k, g in enumerate(fitted)
    ]
    cfg = section("imu.bound", {"line_tolerance": tolerance})
    _, fits, _, _ = bound_channels(specs, cfg)
    model = fits["accel_x"].model
    covered = []
    for g in f0 * (1 + rng.uniform(-spread, spread, 200)):
        fb, truth = binned(float(g), params)
        covered.append(bool(np.all(truth <= model.sampled_psd(fb, 1.0 / RATE) * (1 + 1e-9))))
    return float(np.mean(covered)), fits["accel_x"].stationary_variance(1.0 / RATE)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--populations", type=int, default=10)
    args = ap.parse_args()
    print(
        f"{stamp(__file__)}: {args.populations} populations, 4 units fitted, 200 new each, {HOURS:g} h at {RATE:g} Hz"
    )
    print(
        "| line spread between units | imu.bound.line_tolerance | new units covered (median, worst) "
        "| variance per sample / fixed lines' (median) |"
    )
    print("|---|---|---|---|")
    for spread in (0.05, 0.2):
        fixed = [one(s, spread, 0.0) for s in range(args.populations)]
        for tol in (0.0, 0.25):
            res = fixed if tol == 0 else [one(s, spread, tol) for s in range(args.populations)]
            cov = np.array([r[0] for r in res])
            ratio = np.array([r[1] / f[1] for r, f in zip(res, fixed)])
            row = (
                f"| +-{100 * spread:.0f} % | {tol:g} | {np.median(cov):.3f}, {cov.min():.3f} | {np.median(ratio):.2f} |"
            )
            print(row, flush=True)


if __name__ == "__main__":
    main()
