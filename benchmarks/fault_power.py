"""Power of the storm-fault detectors (Appendix A): probability of detection, localisation, false alarms.

Stations are a stationary FOGM (sigma, tau) plus the fleet's white noise (4 mm) and 2 % random gaps at
5-min sampling (:func:`tropobound.synthetic.fleet.storm_station_series`); a storm is a mean change of
A lasting D with linear ramps of R at each end. Each series goes through the workflow's detector
(:func:`tropobound.segmentation.classify.detect_faults`) with its default thresholds, for both
``fault_method``s: ``changepoint`` (the default) and ``glr``.

Printed, measured in this run, per detector:
- false alarms per station-year on storm-free years, per (sigma, tau) and pooled (for ``glr`` also
  the annual maximum of the statistic |z|: its 99th percentile is the threshold for 1 false fault
  per 100 station-years);
- the probability of detection of the paper's event (10 cm, 7 days) with ramps 0, 3 and 6 h over the
  (sigma, tau) grid, and the error of the detected start and end (h) and the real-time delay (h);
- sweeps of A, D and R at a reference station;
- the trade-off: detection of the paper's event at the noisiest target station against false alarms,
  for a range of ``glr`` thresholds, with the change-point detector's single point.

With ``--residuals`` (netCDF files of ``residual(station, time)``, e.g. the workflow's
``results/residuals/mops/00000.nc`` from ``config/suominet_multiyear.yaml``, its one batch), also the detections on real
residuals per station-year, by threshold, and the fraction of them that another station of the same
file shares (same sign, within a day): a shift seen across a region is weather, not a station fault.

Run:  .venv/bin/python benchmarks/fault_power.py [--years 25] [--reps 30] [--seed 1] [--days 365]
      [--residuals results/residuals/mops/00000.nc ...]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from tropobound.segmentation.classify import ClassifyParams, Fault, detect_faults
from tropobound.synthetic.fleet import DAY, storm_station_series

DT = 300.0
SIGMAS = (0.01, 0.03, 0.05, 0.06)
TAUS_H = (2.0, 8.0, 24.0, 30.0)
GLR = ClassifyParams(fault_method="glr")
CHANGEPOINT = ClassifyParams(fault_method="changepoint")
THRESHOLDS = (4.0, 4.5, 5.0, 5.5, 6.0, 6.5, 7.0, 8.0, 10.0, 12.0, 15.0)


def _candidates(x: np.ndarray, dt: float, params: ClassifyParams) -> list[Fault]:
    """Every fault the detector would report at any threshold (``glr``: threshold 0) or at its own."""
    return detect_faults(x, dt, replace(params, fault_glr_threshold=0.0) if params.fault_method == "glr" else params)


def storm_free_year(rng, sigma, tau, params) -> tuple[float, int]:
    """A storm-free year: (the largest |z| of the candidates past the amplitude gate, faults at the default)."""
    x = storm_station_series(rng, int(365 * DAY / DT), DT, sigma, tau)
    found = _candidates(x, DT, params)
    zmax = max((abs(f.z) for f in found), default=0.0)
    if params.fault_method != "glr":
        return zmax, len(found)
    return zmax, sum(abs(f.z) >= params.fault_glr_threshold for f in found)


def storm_trial(rng, sigma, tau, A, D, R, params, days):
    """One storm series: (detected at the default, |z| of the best overlapping candidate or 0,
    start error h, end error h, real-time delay h)."""
    n = int(days * DAY / DT)
    start = int(n * 0.4) + int(rng.integers(0, int(DAY / DT)))
    x = storm_station_series(rng, n, DT, sigma, tau, step_m=A, start=start, duration_s=D, ramp_s=R)
    stop = start + int(round(D / DT)) + int(round(R / DT))
    found = _candidates(x, DT, params)
    hits = [f for f in found if f.start < stop and f.stop > start and np.sign(f.step_m) == np.sign(A)]
    if not hits:
        return False, 0.0, np.nan, np.nan, np.nan
    f = max(hits, key=lambda f: abs(f.z))
    detected = params.fault_method != "glr" or abs(f.z) >= params.fault_glr_threshold
    if params.fault_method == "glr" and detected:
        # the real-time delay at the configured threshold (the scan above has none, to measure |z| itself)
        at = [g for g in detect_faults(x, DT, params) if g.start < stop and g.stop > start]
        delay = at[0].delay_s / 3600 if at else np.nan
    else:
        delay = f.delay_s / 3600
    return detected, abs(f.z), (f.start - start) * DT / 3600, (f.stop - stop) * DT / 3600, delay


def false_alarms(rng, params, years) -> list[np.ndarray]:
    """Per (sigma, tau): an array (years, 2) of (annual max |z|, faults at the default)."""
    print("sigma_cm tau_h  FA/station-yr  annual max |z|: median  p90  max")
    pooled = []
    for s in SIGMAS:
        for th in TAUS_H:
            m = np.array([storm_free_year(rng, s, th * 3600, params) for _ in range(years)])
            pooled.append(m)
            z = m[:, 0]
            print(
                f"{100 * s:8.0f} {th:5.0f}  {m[:, 1].sum() / len(m):13.3f}  {np.median(z):21.2f} "
                f"{np.quantile(z, 0.9):4.2f} {z.max():4.2f}"
            )
    allm = np.concatenate(pooled)
    print(
        f"pooled: {len(allm)} station-years, {int(allm[:, 1].sum())} false faults "
        f"({allm[:, 1].sum() / len(allm):.4f} per station-year)"
    )
    return pooled


def papers_event(rng, params, reps, days) -> None:
    print("sigma_cm tau_h ramp_h  P_detect  |start err| h  |end err| h  delay h (medians)")
    for s in SIGMAS:
        for th in TAUS_H:
            for R in (0.0, 3.0, 6.0):
                r = np.array(
                    [storm_trial(rng, s, th * 3600, 0.10, 7 * DAY, R * 3600, params, days) for _ in range(reps)],
                    dtype=float,
                )
                det = r[:, 0] > 0
                se, ee, dl = (np.nanmedian(np.abs(r[det, k])) if det.any() else np.nan for k in (2, 3, 4))
                print(f"{100 * s:8.0f} {th:5.0f} {R:6.0f}  {det.mean():8.2f}  {se:13.1f}  {ee:11.1f}  {dl:7.1f}")


def sweeps(rng, params, reps, days) -> None:
    ref = dict(A=0.10, D=7 * DAY, R=6 * 3600.0)
    for key, values, unit in (
        ("A", (0.03, 0.05, 0.10, 0.20), "cm"),
        ("D", (1, 3, 7, 14), "d"),
        ("R", (0, 3, 6, 12), "h"),
    ):
        out = []
        for v in values:
            cfg = {**ref, key: v * (DAY if key == "D" else 3600 if key == "R" else 1)}
            r = [storm_trial(rng, 0.03, 8 * 3600, cfg["A"], cfg["D"], cfg["R"], params, days) for _ in range(reps)]
            out.append(f"{v * 100 if key == 'A' else v:g} {unit}: {np.mean([t[0] for t in r]):.2f}")
        print(f"{key}: P_detect " + ", ".join(out))


def _shared(r, pool) -> bool:
    """Whether another station of ``pool`` has a shift of the same sign within a day of candidate ``r``."""
    day = np.timedelta64(1, "D")
    o = pool[(pool.station != r.station) & (np.sign(pool.step) == np.sign(r.step))]
    return bool(((o.start <= r.stop + day) & (o.stop >= r.start - day)).any())


def real_residuals(paths: list[str]) -> None:
    """Detections on real residuals per station-year by threshold, and the share seen at another station."""
    import pandas as pd
    import xarray as xr

    for path in paths:
        with xr.open_dataset(path) as ds:
            t = ds["time"].values
            dt = float((t[1] - t[0]) / np.timedelta64(1, "s"))
            rows, years = [], 0.0
            for sid in ds["station"].values:
                x = ds["residual"].sel(station=sid).values.astype(float)
                years += np.isfinite(x).sum() * dt / (365.25 * DAY)
                for method, params in (("glr", GLR), ("changepoint", CHANGEPOINT)):
                    for f in _candidates(x, dt, params):
                        rows.append((method, str(sid), t[f.start], t[min(f.stop, t.size - 1)], f.step_m, abs(f.z)))
        c = pd.DataFrame(rows, columns=["method", "station", "start", "stop", "step", "z"])
        print(f"\n{path}: {ds.sizes['station']} stations, {years:.1f} station-years of data, sampling {dt:g} s")
        g, cp = c[c.method == "glr"], c[c.method == "changepoint"]
        pool = g[g.z >= 4.0]  # a shift another station shares need not pass the threshold there
        print("detector  threshold  faults  per station-yr  shared with another station  median |step| cm")
        for lam in THRESHOLDS:
            s = g[g.z >= lam]
            sh = np.mean([_shared(r, pool) for r in s.itertuples()]) if len(s) else np.nan
            step_cm = 100 * s.step.abs().median()
            print(f"glr       {lam:9.1f}  {len(s):6d}  {len(s) / years:14.2f}  {sh:27.2f}  {step_cm:16.1f}")
        sh = np.mean([_shared(r, pool) for r in cp.itertuples()]) if len(cp) else np.nan
        print(f"changepoint    (k 5)  {len(cp):6d}  {len(cp) / years:14.2f}  {sh:27.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--years", type=int, default=25, help="storm-free station-years per (sigma, tau)")
    ap.add_argument("--reps", type=int, default=30, help="storm series per configuration")
    ap.add_argument("--days", type=float, default=365.0, help="length of a storm series, days")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--method", choices=("both", "glr", "changepoint"), default="both")
    ap.add_argument("--residuals", nargs="*", default=[], help="netCDF files of real residuals (station, time)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    methods = [("changepoint", CHANGEPOINT), ("glr", GLR)]
    methods = [(m, p) for m, p in methods if args.method in ("both", m)]
    pooled = {}
    for name, params in methods:
        rng = np.random.default_rng(args.seed)
        gate = (
            f"threshold |z| >= {params.fault_glr_threshold:g}, block {params.fault_glr_block_s / 3600:g} h"
            if name == "glr"
            else f"k_sigma {params.fault_k_sigma:g}, block {params.fault_block_s / 3600:g} h"
        )
        print(f"\n######## {name}: {gate}, step >= {100 * params.fault_min_step_m:g} cm, storms in {args.days:g} d")
        print("\n== false alarms on storm-free years ==")
        pooled[name] = false_alarms(rng, params, args.years)
        print("\n== the paper's event (10 cm, 7 days) ==")
        papers_event(rng, params, args.reps, args.days)
        print("\n== sweeps at sigma 3 cm, tau 8 h (reference: 10 cm, 7 d, ramps 6 h) ==")
        sweeps(rng, params, args.reps, args.days)

    if "glr" in pooled:
        print("\n== trade-off at sigma 5 cm, tau 24 h, the paper's event with 6 h ramps ==")
        rng = np.random.default_rng(args.seed + 1)
        r = np.array(
            [storm_trial(rng, 0.05, 24 * 3600, 0.10, 7 * DAY, 6 * 3600, GLR, args.days) for _ in range(3 * args.reps)],
            dtype=float,
        )
        z_null = np.concatenate(pooled["glr"])[:, 0]
        z5 = np.concatenate(pooled["glr"][2 * len(TAUS_H) : 3 * len(TAUS_H)])[:, 0]  # sigma 5 cm, every tau
        print("detector     threshold  P_detect  FA/station-yr (sigma 5 cm)  FA/station-yr (pooled)")
        for t in THRESHOLDS[:7]:
            pd_, fa5, fa = np.mean(r[:, 1] >= t), np.mean(z5 >= t), np.mean(z_null >= t)
            print(f"glr          {t:9.1f}  {pd_:8.2f}  {fa5:26.3f}  {fa:22.4f}")
        if "changepoint" in pooled:
            rc = [storm_trial(rng, 0.05, 24 * 3600, 0.10, 7 * DAY, 6 * 3600, CHANGEPOINT, args.days) for _ in r]
            n5 = np.concatenate(pooled["changepoint"][2 * len(TAUS_H) : 3 * len(TAUS_H)])[:, 1]
            nall = np.concatenate(pooled["changepoint"])[:, 1]
            print(
                f"changepoint      (k 5)  {np.mean([t[0] for t in rc]):8.2f}  {n5.sum() / n5.size:26.3f}  "
                f"{nall.sum() / nall.size:22.4f}"
            )
    if args.residuals:
        print("\n== real residuals ==")
        real_residuals(args.residuals)
    print(f"\n{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
