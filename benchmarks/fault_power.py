"""Power of the storm-fault detector (Appendix A): probability of detection, localisation, false alarms.

Stations are a stationary FOGM (sigma, tau) plus the fleet's white noise (4 mm) and 2 % random gaps at
5-min sampling (:func:`tropobound.synthetic.fleet.storm_station_series`); a storm is a mean change of
A lasting D with linear ramps of R at each end. Each series goes through the workflow's detector
(:func:`tropobound.segmentation.classify.detect_faults`, ``fault_method: glr``) with its default thresholds.

Printed, measured in this run:
- false alarms per station-year on storm-free years, per (sigma, tau) and pooled, and the annual
  maximum of the statistic |z| (its 99th percentile is the threshold for 1 false fault per 100
  station-years);
- the probability of detection of the paper's event (10 cm, 7 days) with ramps 0, 3 and 6 h over the
  (sigma, tau) grid, and the error of the detected start and end (h) and the real-time delay (h);
- sweeps of A, D and R at a reference station;
- the trade-off: detection of the paper's event at the noisiest target station against false alarms,
  for a range of thresholds.

Run:  .venv/bin/python benchmarks/fault_power.py [--years 25] [--reps 30] [--seed 1]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from tropobound.segmentation.classify import ClassifyParams, detect_faults
from tropobound.synthetic.fleet import DAY, storm_station_series

DT = 300.0
SIGMAS = (0.01, 0.03, 0.05, 0.06)
TAUS_H = (2.0, 8.0, 24.0, 30.0)


def annual_max_z(rng, sigma, tau, params) -> float:
    """The largest |z| of a storm-free year's candidates whose step passes the amplitude gate."""
    x = storm_station_series(rng, int(365 * DAY / DT), DT, sigma, tau)
    found = detect_faults(x, DT, replace(params, fault_glr_threshold=0.0))
    return max((abs(f.z) for f in found), default=0.0)


def storm_trial(rng, sigma, tau, A, D, R, params, days=90.0):
    """One storm series: (z of the best candidate overlapping the storm or 0, start err h, end err h, delay h)."""
    n = int(days * DAY / DT)
    start = int(n * 0.4) + int(rng.integers(0, int(DAY / DT)))
    x = storm_station_series(rng, n, DT, sigma, tau, step_m=A, start=start, duration_s=D, ramp_s=R)
    stop = start + int(round(D / DT)) + int(round(R / DT))
    found = detect_faults(x, DT, replace(params, fault_glr_threshold=0.0))
    hits = [f for f in found if f.start < stop and f.stop > start and np.sign(f.step_m) == np.sign(A)]
    if not hits:
        return 0.0, np.nan, np.nan, np.nan
    f = max(hits, key=lambda f: abs(f.z))
    # the real-time delay at the configured threshold (the scan above has none, to measure |z| itself)
    at = [g for g in detect_faults(x, DT, params) if g.start < stop and g.stop > start]
    delay = at[0].delay_s / 3600 if at else np.nan
    return abs(f.z), (f.start - start) * DT / 3600, (f.stop - stop) * DT / 3600, delay


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--years", type=int, default=25, help="storm-free station-years per (sigma, tau)")
    ap.add_argument("--reps", type=int, default=30, help="storm series per configuration")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    params = ClassifyParams(fault_method="glr")
    lam = params.fault_glr_threshold
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()

    print(
        f"threshold |z| >= {lam:g}, step >= {100 * params.fault_min_step_m:g} cm, "
        f"block {params.fault_glr_block_s / 3600:g} h"
    )
    print("\n== false alarms on storm-free years ==")
    print("sigma_cm tau_h  FA/station-yr  annual max |z|: median  p90  max  Gumbel p99")
    from scipy.stats import gumbel_r

    pooled, p99 = [], []
    for s in SIGMAS:
        for th in TAUS_H:
            m = np.array([annual_max_z(rng, s, th * 3600, params) for _ in range(args.years)])
            pooled.append(m)
            pos = m[m > 0]  # a year with no candidate past the amplitude gate has no maximum
            frac = pos.size / m.size
            q = float(gumbel_r.ppf(1 - 0.01 / frac, *gumbel_r.fit(pos))) if pos.size >= 5 and frac > 0.01 else 0.0
            p99.append(q)
            print(
                f"{100 * s:8.0f} {th:5.0f}  {np.mean(m >= lam):13.3f}  {np.median(m):21.2f} "
                f"{np.quantile(m, 0.9):4.2f} {m.max():4.2f}  {q:10.2f}"
            )
    allm = np.concatenate(pooled)
    print(f"threshold for at most 1 per 100 station-years at every (sigma, tau), by Gumbel fits: {max(p99):.2f}")
    print(
        f"pooled: {allm.size} station-years, FA/station-yr {np.mean(allm >= lam):.4f}; "
        f"|z| for 1 per 100 station-years (99th percentile): {np.quantile(allm, 0.99):.2f}"
    )

    print("\n== the paper's event (10 cm, 7 days) ==")
    print("sigma_cm tau_h ramp_h  P_detect  |start err| h  |end err| h  delay h (medians)")
    for s in SIGMAS:
        for th in TAUS_H:
            for R in (0.0, 3.0, 6.0):
                r = np.array(
                    [storm_trial(rng, s, th * 3600, 0.10, 7 * DAY, R * 3600, params) for _ in range(args.reps)]
                )
                det = r[:, 0] >= lam
                se, ee, dl = (np.nanmedian(np.abs(r[det, k])) if det.any() else np.nan for k in (1, 2, 3))
                print(f"{100 * s:8.0f} {th:5.0f} {R:6.0f}  {det.mean():8.2f}  {se:13.1f}  {ee:11.1f}  {dl:7.1f}")

    print("\n== sweeps at sigma 3 cm, tau 8 h (reference: 10 cm, 7 d, ramps 6 h) ==")
    ref = dict(A=0.10, D=7 * DAY, R=6 * 3600.0)
    for key, values, unit, scale in (
        ("A", (0.03, 0.05, 0.10, 0.20), "cm", 100),
        ("D", (1, 3, 7, 14), "d", 1),
        ("R", (0, 3, 6, 12), "h", 1),
    ):
        for v in values:
            cfg = {**ref, key: v * (DAY if key == "D" else 3600 if key == "R" else 1)}
            r = np.array(
                [storm_trial(rng, 0.03, 8 * 3600, cfg["A"], cfg["D"], cfg["R"], params) for _ in range(args.reps)]
            )
            det = r[:, 0] >= lam
            print(f"{key} = {v * scale if key == 'A' else v:g} {unit}: P_detect {det.mean():.2f}")

    print("\n== trade-off at sigma 5 cm, tau 24 h, the paper's event with 6 h ramps ==")
    r = np.array([storm_trial(rng, 0.05, 24 * 3600, 0.10, 7 * DAY, 6 * 3600, params) for _ in range(3 * args.reps)])
    null = np.concatenate(pooled[2 * len(TAUS_H) : 3 * len(TAUS_H)])  # sigma 5 cm, every tau
    print("threshold  P_detect  FA/station-yr (sigma 5 cm)  FA/station-yr (pooled)")
    for t in (4.0, 4.5, 5.0, 5.5, 6.0, 6.5):
        print(f"{t:9.1f}  {np.mean(r[:, 0] >= t):8.2f}  {np.mean(null >= t):26.3f}  {np.mean(allm >= t):22.4f}")
    print(f"\n{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
