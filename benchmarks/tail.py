"""Tail probabilities checked by Monte Carlo: the level each request reaches on stations' *true* PSDs, and its price.

For each population law of ``tropobound.synthetic.laws`` (bounded; log-normal sigma and tau; a Pareto share), each
with FOGM and FOGM + white stations and a slowly varying share:

1. ``--new`` new stations are drawn and their true windowed PSDs computed from their parameters (no series);
   for each requested level the *true quantile bound* is the tightest FOGM that a fraction ``level`` of them
   lies under (``quantile_bound``);
2. ``--fleets`` fleets of ``--stations`` stations are drawn, their series simulated and estimated by Eq. 13,
   and each fleet is fitted and calibrated as the workflow does (``check_fleet``: the defaults,
   ``bound.confidence`` 0.95, the noise correction on) at every level;
3. each fleet's offered bound is checked against the new stations' true PSDs: its *realised exceedance* is the
   share of them above it somewhere.

Printed per law and level: how the lift was set; the share of fleets whose realised exceedance is at most
``1 - level`` (within Monte Carlo error: ``+ 2 sqrt(p / new)``), which the stated confidence says is at least
0.95; the median and 95th percentile of the realised exceedance; and the median over fleets of the offered sigma
over the true quantile bound's (1 is as tight as the truth allows). The paper's bound (no lift) is the first row.

Run:  .venv/bin/python benchmarks/tail.py [--fleets 100] [--stations 100] [--new 1000000] [--write [NAME]]
(``--write`` also writes the table to docs/benchmarks/tail.md, or NAME there.)
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from timing import publish, stamp  # benchmarks/timing.py

from tropobound.spectral.psd import frequency_grid, max_lag_samples
from tropobound.synthetic.laws import LAWS, check_fleet, draw, quantile_bound, true_psds

DT, T1, T2 = 900.0, 3 * 3600.0, 6 * 3600.0
LEVELS = (0.95, 0.99, 0.999, 0.9999, 0.99999)
TAUS = np.geomspace(600.0, 1e6, 80)


def one_law(name: str, fleets: int, stations: int, n_new: int, seed: int) -> list[str]:
    """Table rows for one law."""
    rng = np.random.default_rng([seed, list(LAWS).index(name)])
    f = frequency_grid(max_lag_samples(T2, DT), DT)
    new = true_psds(draw(LAWS[name], n_new, rng), DT, T1, T2)
    truth = dict(zip(LEVELS, quantile_bound(new, f, DT, [1.0 - lv for lv in LEVELS], TAUS)[0]))
    res = [check_fleet(LAWS[name], new, LEVELS, rng, n_stations=stations) for _ in range(fleets)]
    exc = np.array([r.exceedance for r in res])
    sig = np.array([r.sigma_m for r in res])
    paper = np.array([r.paper_exceedance for r in res])
    paper_sig = np.array([r.paper_sigma_m for r in res])
    rows = [
        f"| {name} | paper (no lift) | - | - | {np.median(paper):.2e} | {np.quantile(paper, 0.95):.2e} | "
        f"{np.median(paper_sig) / truth[0.95]:.2f} (vs 0.95) | {100 * np.median(paper_sig):.2f} |"
    ]
    for j, lv in enumerate(LEVELS):
        p = 1.0 - lv
        ok = np.mean(exc[:, j] <= p + 2.0 * np.sqrt(p / n_new))
        methods = sorted({r.method[j] for r in res})
        rows.append(
            f"| {name} | {lv:g} | {'/'.join(methods)} | {ok:.2f} | {np.median(exc[:, j]):.2e} | "
            f"{np.quantile(exc[:, j], 0.95):.2e} | {np.median(sig[:, j]) / truth[lv]:.2f} | "
            f"{100 * np.median(sig[:, j]):.2f} |"
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fleets", type=int, default=100)
    ap.add_argument("--stations", type=int, default=100)
    ap.add_argument("--new", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--laws", nargs="*", default=list(LAWS))
    ap.add_argument("--write", nargs="?", const="tail.md", default=None, help="write the table to docs/benchmarks/")
    args = ap.parse_args()
    t0 = time.perf_counter()
    lines = [
        f"{stamp(__file__)}: {args.fleets} fleets of {args.stations} stations per law, {args.new} new stations, "
        f"{int(2880 * DT / 86400)} days at {DT:g} s, window T1 {T1 / 3600:g} h, T2 {T2 / 3600:g} h, confidence 0.95",
        "",
        "| law | level | method | fleets with realised exceedance <= 1 - level | median realised exceedance "
        "| p95 realised exceedance | sigma / true quantile bound (median) | sigma, cm (median) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in args.laws:
        lines += one_law(name, args.fleets, args.stations, args.new, args.seed)
        print("\n".join(lines[-len(LEVELS) - 1 :]), flush=True)
    lines += ["", f"({time.perf_counter() - t0:.0f} s)"]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        publish(args.write, text)


if __name__ == "__main__":
    main()
