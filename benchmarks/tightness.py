"""Tight as well as safe: the coverage each setting reaches on stations the fit never saw, and its price in sigma.

Monte Carlo over synthetic populations with known truth (``tropobound.synthetic.population``: FOGM and FOGM +
white stations, a share slowly varying over the season, a few unstable ones with a random walk, random gaps).
For each population one draw of ``--stations`` stations is fitted by the library call (``tropobound.fit_bound``,
the workflow's stages) and a second draw of as many new stations is checked against the bound: a new station is
*covered* when the envelope of its segments' estimates lies under the bound at every frequency of the fit.

Settings measured, each with the calibration's lift taken from the same held-out scores:
- ``paper``: Eq. 19 on the Eq. 13 estimates, no lift (``bound.coverage: null``, ``psd.confidence: 0``);
- ``confidence``: the envelope of the upper 0.95 limits, no lift;
- ``calibrated c``: the default, the paper's bound lifted to ``bound.coverage = c`` (split-conformal);
- ``confidence + calibrated 0.95``: the two stacked.

Printed per setting: the level requested, the coverage reached (the share of new stations covered, with its
binomial standard error), the worst new station's excess (dB, over all populations), the share of the new
stable stations whose true windowed PSD lies under the bound and the worst one's excess (dB: over all populations,
and the median over populations of each population's worst), the share of populations none of whose new stations'
true PSDs exceeds the bound by more than 1 dB, and the median over
populations of sigma over the tightest FOGM covering every true windowed PSD of the fitted draw (its stable
stations).

Run:  .venv/bin/python benchmarks/tightness.py [--populations 200] [--stations 100] [--days 12]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from timing import stamp  # benchmarks/timing.py

import tropobound
from tropobound.stages.coverage import conformal_rank
from tropobound.synthetic.population import against_truth, draw_population, draw_stations, held_out_scores

DT = 900.0
T1, T2 = 3 * 3600.0, 6 * 3600.0
WINDOW = {"window": {"T1_s": T1, "T2_s": T2}}
LEVELS = (0.8, 0.9, 0.95, 0.99)


def lift(scores: np.ndarray, level: float) -> float:
    """The calibration's lift at ``level`` from the held-out scores (dB, floored at 0)."""
    s = np.sort(scores)
    return max(0.0, float(s[min(conformal_rank(s.size, level), s.size) - 1]))


def one_population(seed: int, n: int, days: float) -> dict:
    """Fit on one draw, check on another; per setting the new stations' excess over the bound and sigma."""
    rng = np.random.default_rng(seed)
    pop = draw_population(rng)
    fit_ds, truth, unstable = draw_stations(pop, n, seed=2 * seed + 1, days=days, sample_interval_s=DT)
    new_ds, new_truth, new_unstable = draw_stations(pop, n, seed=2 * seed + 2, days=days, sample_interval_s=DT)
    out = {}
    for name, conf in (("paper", 0.0), ("confidence", 0.95)):
        cfg = {**WINDOW, "psd": {"confidence": conf}, "bound": {"coverage": None}}
        b = tropobound.fit_bound(fit_ds, config=cfg)
        ratio, truth_excess = against_truth(b, truth, unstable, new_truth, new_unstable, dt=DT, T1=T1, T2=T2, days=days)
        scores = np.array([u.score_db for u in b.calibration.units])
        new = held_out_scores(b.model, new_ds, cfg)
        out[name] = {"excess": new, "truth": truth_excess, "sigma_ratio": ratio, "scores": scores}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--populations", type=int, default=200)
    ap.add_argument("--stations", type=int, default=100)
    ap.add_argument("--days", type=float, default=12.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    results = [one_population(args.seed + i, args.stations, args.days) for i in range(args.populations)]
    settings = [("paper", "paper", None), ("confidence", "confidence", None)]
    settings += [(f"calibrated {c:g}", "paper", c) for c in LEVELS]
    settings += [("confidence + calibrated 0.95", "confidence", 0.95)]
    print(
        f"{stamp(__file__)}: {args.populations} populations x "
        f"{args.stations} stations fitted, {args.stations} new ones checked, {args.days:g} days at {DT:g} s, "
        f"{time.perf_counter() - t0:.0f} s"
    )
    print(
        "| setting | requested | coverage reached (+- 1 se) | worst new station (dB) | new true PSDs covered "
        "| worst true PSD (dB): all, median population | populations with none short by > 1 dB "
        "| sigma / truth (median, p90) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for label, base, level in settings:
        excess, ratio, truth = [], [], []
        for r in results:
            d = r[base]
            db = lift(d["scores"], level) if level else 0.0
            excess.append(d["excess"] - db)
            truth.append(d["truth"] - db)
            ratio.append(d["sigma_ratio"] * 10 ** (db / 20))
        worst = np.array([x.max() for x in truth])
        e, t = np.concatenate(excess), np.concatenate(truth)
        p = float(np.mean(e <= 1e-9))
        se = float(np.sqrt(p * (1 - p) / e.size))
        req = f"{level:g}" if level else "-"
        print(
            f"| {label} | {req} | {p:.3f} +- {se:.3f} | {e.max():+.2f} | {np.mean(t <= 1e-9):.3f} | {t.max():+.2f}, "
            f"{np.median(worst):+.2f} | {np.mean(worst <= 1.0):.3f} | "
            f"{np.median(ratio):.2f}, "
            f"{np.quantile(ratio, 0.9):.2f} |"
        )
    sys.stdout.flush()


if __name__ == "__main__":
    main()
