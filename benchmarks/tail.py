"""Tail levels on the workflow's own fleets: what each level reaches on new stations' true PSDs, and its price.

For each population law of ``tropobound.synthetic.laws`` (bounded; log-normal; a tenth Pareto(4); 2 % Pareto(2);
bounded with a fifth of short records), each with FOGM and FOGM + white stations and a slowly varying share:

1. ``--new`` new stations are drawn and their true windowed PSDs computed from their parameters (no series); for
   each level the *true quantile bound* is the tightest FOGM that a fraction ``level`` of them lies under;
2. ``--fleets`` fleets of ``--stations`` stations are drawn as the default fleet generator draws them (``--days``
   at 5 min, its gaps and outages, the law's parameters) and run through the workflow's stages with its defaults
   (validation, segmentation and classification, Eq. 13, the held-out calibration: ``workflow_fleet``); every
   level is the lift of the same held-out units;
3. the *oracle* of each fleet is the same calibration on its units' true scores (their true PSDs against the same
   bounds): what the calibration would give with no estimation noise;
4. each fleet's lifted bound is checked against the new stations' true PSDs: its *realised exceedance* is the
   share of them above it somewhere.

Printed per law and level: how the lift was set (refused: an error naming the units needed); the share of fleets
whose realised exceedance is at most ``1 - level`` (within Monte Carlo error, ``+ 2 sqrt(p / new)``), which the
stated confidence says is at least 0.95, and the oracle's share (what the method reaches without noise); the
median realised exceedance; the median over fleets of the sigma over the oracle's and over the true quantile
bound's (1 is as tight as the truth allows), and the oracle's over the true quantile bound's. The paper's bound
(no lift) is the first row. A last line per law: the noise correction's kappa, and the scores' estimation error
(score - true score, dB: mean and sd, over all units and the 25 largest; corrected score - true score).

Run:  .venv/bin/python benchmarks/tail.py [--fleets 100] [--stations 100] [--days 365] [--new 200000]
      [--workers 2] [--laws bounded ...] [--write [NAME]]
(``--write`` also writes the table to docs/benchmarks/tail.md, or NAME there.)
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from timing import publish, stamp  # benchmarks/timing.py

from tropobound.config import settings
from tropobound.config_types import section
from tropobound.spectral.psd import frequency_grid, max_lag_samples
from tropobound.synthetic.laws import LAWS, WorkflowFleet, draw, quantile_bound, true_psds, workflow_fleet

LEVELS = (0.95, 0.99, 0.999, 0.9999, 0.99999)
TAUS = np.geomspace(600.0, 1e6, 80)
DT = 300.0  # the default fleet's sample interval, s
CHUNK = 20_000


def _fleet(job: tuple) -> WorkflowFleet:
    name, seed, stations, days = job
    return workflow_fleet(LAWS[name], LEVELS, seed, n_stations=stations, days=days)


def new_stations(name: str, n_new: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Return the new stations' true PSDs (float32, m2/Hz, the default Eq. 13 grid) and each level's true sigma (m)."""
    cfg = section("", settings({}))
    T1, T2, pad = cfg.window.T1_s, cfg.window.T2_s, cfg.psd.pad_factor
    st = draw(LAWS[name], n_new, np.random.default_rng([seed, list(LAWS).index(name), 1]))
    true = np.concatenate(
        [true_psds(st[i : i + CHUNK], DT, T1, T2, pad).astype(np.float32) for i in range(0, n_new, CHUNK)]
    )
    f = frequency_grid(max_lag_samples(T2, DT), DT, pad)
    return true, quantile_bound(true, f, DT, [1.0 - lv for lv in LEVELS], TAUS)[0]


def one_law(name: str, args: argparse.Namespace, pool: ProcessPoolExecutor) -> list[str]:
    """Return the table rows of one law."""
    jobs = [
        (name, 10_000 * args.seed + 100 * list(LAWS).index(name) + k, args.stations, args.days)
        for k in range(args.fleets)
    ]
    res = list(pool.map(_fleet, jobs))
    new, truth = new_stations(name, args.new, args.seed)
    needs = [r.need_db(new) for r in res]
    del new
    exc = np.array([[np.mean(n > v) if np.isfinite(v) else np.nan for v in r.lift_db] for r, n in zip(res, needs)])
    oexc = np.array(
        [[np.mean(n > v) if np.isfinite(v) else np.nan for v in r.oracle_lift_db] for r, n in zip(res, needs)]
    )
    sig = np.array([r.sigma_m(r.lift_db) for r in res])
    osig = np.array([r.sigma_m(r.oracle_lift_db) for r in res])
    paper_exc = np.array([np.mean(n > 0) for n in needs])
    paper_sig = np.array([r.paper_sigma_m for r in res])
    rows = [
        f"| {name} | paper (no lift) | - | - | {np.median(paper_exc):.1e} | - | "
        f"{np.median(paper_sig) / truth[0]:.2f} (vs 0.95) | - | {100 * np.median(paper_sig):.2f} |"
    ]
    for j, lv in enumerate(LEVELS):
        p = 1.0 - lv
        tol = p + 2.0 * np.sqrt(p / args.new)
        ok = exc[:, j][np.isfinite(exc[:, j])] <= tol
        ook = oexc[:, j][np.isfinite(oexc[:, j])] <= tol
        methods = sorted({r.method[j] for r in res})
        refused = np.mean([r.method[j] == "refused" for r in res])
        rows.append(
            f"| {name} | {lv:g} | {'/'.join(methods)}{f' ({refused:.0%} refused)' if refused else ''} | "
            f"{np.mean(ok) if ok.size else float('nan'):.2f} ({np.mean(ook) if ook.size else float('nan'):.2f}) | "
            f"{np.nanmedian(exc[:, j]):.1e} | "
            f"{np.nanmedian(sig[:, j] / osig[:, j]):.2f} | {np.nanmedian(sig[:, j]) / truth[j]:.2f} | "
            f"{np.nanmedian(osig[:, j]) / truth[j]:.2f} | {100 * np.nanmedian(sig[:, j]):.2f} |"
        )
    err = np.concatenate([r.score_db - r.true_db for r in res])
    top = np.concatenate([(r.score_db - r.true_db)[np.argsort(r.score_db)[-25:]] for r in res])
    left = np.concatenate([r.corrected_db - r.true_db for r in res])
    rows.append(
        f"| {name} | (noise) | kappa {np.median([r.kappa for r in res]):.3f}; segments/station "
        f"{np.mean([r.segments for r in res]):.2f} | score - true: all {err.mean():+.2f} +- {err.std():.2f} dB, "
        f"25 largest {top.mean():+.2f} +- {top.std():.2f} dB; corrected - true {left.mean():+.2f} +- "
        f"{left.std():.2f} dB | | | | | |"
    )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fleets", type=int, default=100)
    ap.add_argument("--stations", type=int, default=100)
    ap.add_argument("--days", type=float, default=None, help="record length, days (default: a year)")
    ap.add_argument("--new", type=int, default=200_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--laws", nargs="*", default=list(LAWS))
    ap.add_argument("--write", nargs="?", const="tail.md", default=None, help="write the table to docs/benchmarks/")
    args = ap.parse_args()
    t0 = time.perf_counter()
    lines = [
        f"{stamp(__file__)}: {args.fleets} fleets of {args.stations} stations per law, "
        f"{f'{args.days:g} days' if args.days else 'a year'} at {DT:g} s through the workflow's stages and defaults, "
        f"{args.new} new stations, confidence 0.95",
        "",
        "| law | level | method | fleets with realised exceedance <= 1 - level (the oracle's) "
        "| median realised exceedance "
        "| sigma / oracle's (median) | sigma / true quantile bound (median) | oracle / true quantile bound (median) "
        "| sigma, cm (median) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    with ProcessPoolExecutor(args.workers) as pool:
        for name in args.laws:
            rows = one_law(name, args, pool)
            print("\n".join(rows), flush=True)
            lines += rows
    lines += ["", f"({time.perf_counter() - t0:.0f} s on {args.workers} workers)"]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        publish(args.write, text)


if __name__ == "__main__":
    main()
