"""Growth of every stage with the fleet: wall time, CPU and peak memory per rule at 100 and 1,000 stations.

    .venv/bin/python benchmarks/scale.py                  # 100 and 1,000 stations x 1 year, 2 cores
    .venv/bin/python benchmarks/scale.py --sizes 100 300  # other sizes
    .venv/bin/python benchmarks/scale.py --big            # adds 10,000 stations (about 15 min or more)
    .venv/bin/python benchmarks/scale.py --sizes 100 --years 1 2   # growth in years at 100 stations

Each size is a fresh run of the whole workflow on the synthetic fleet (`synthetic.n_stations`,
`synthetic.days`) in a temporary directory, measured in the same invocation, so the ratios
between sizes are comparable on a noisy machine. Per rule it prints the wall time summed over
the rule's jobs, their CPU time, the largest resident memory of any one job (Snakemake's
`benchmark:` files) and the number of jobs; then the growth from the smallest size to each
larger one, against the growth in station-years (linear scaling gives a ratio of 1), and the
sizes of the report files.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
from timing import rule_table, stamp  # benchmarks/timing.py

ROOT = Path(__file__).resolve().parents[1]
TARGETS = {1000: 130.0, 10000: 900.0}  # whole-run seconds on 2 cores (issue 13)
MEM_LIMIT_MIB = 1536


def rule_of(tsv: Path) -> str:
    name = tsv.stem
    for batch_rule in ("psd_batch", "verify_batch"):
        if name.startswith(batch_rule):
            return batch_rule
    return name


def run_size(n: int, years: float, cores: int, keep: Path | None) -> tuple[float, pd.DataFrame, dict]:
    with tempfile.TemporaryDirectory(dir=keep) as d:
        cfg = Path(d) / "scale.yaml"
        cfg.write_text(f"synthetic: {{n_stations: {n}, days: {365 * years:g}}}\n")
        cmd = [sys.executable, "-m", "snakemake", "--snakefile", str(ROOT / "Snakefile"), "--cores", str(cores)]
        cmd += ["--directory", d, "--configfile", str(cfg)]
        t0 = time.perf_counter()
        res = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if res.returncode != 0:
            raise SystemExit(f"run of {n} stations failed:\n{res.stderr[-3000:]}")
        table = rule_table((Path(d) / "results").rglob("benchmarks/*.tsv"), rule_of)
        sizes = {p.name: p.stat().st_size / 2**20 for p in (Path(d) / "results" / "report").glob("*.*")}
        copy = Path(d) / "results/data/residuals.nc"  # absent: validation read the input in place
        sizes["data/residuals.nc"] = copy.stat().st_size / 2**20 if copy.exists() else 0.0
        return wall, table, sizes


def _cell(table: pd.DataFrame, rule: str, col: str) -> float:
    return float(table[col].get(rule, float("nan")))


def markdown(results: dict, cases: list) -> str:
    """The README's table: one column per size, the rows the README shows (from the same run)."""
    rows = {
        "whole run": lambda w, t, f: f"{w:.0f} s",
        "PSD jobs (CPU)": lambda w, t, f: (
            f"{_cell(t, 'psd_batch', 'cpu_s'):.0f} s, {_cell(t, 'psd_batch', 'jobs'):.0f} jobs"
        ),
        "Kalman-check jobs (CPU)": lambda w, t, f: (
            f"{_cell(t, 'verify_batch', 'cpu_s'):.0f} s, {_cell(t, 'verify_batch', 'jobs'):.0f} jobs"
        ),
        "simulation and validation (wall)": lambda w, t, f: f"{_cell(t, 'validate_residuals', 'wall_s'):.1f} s",
        "fit, figures, report (wall)": lambda w, t, f: (
            ", ".join(f"{_cell(t, r, 'wall_s'):.1f}" for r in ("fit_bound", "report_figures", "report")) + " s"
        ),
        "largest job": lambda w, t, f: f"{t['peak_mib'].max():.0f} MiB ({t['peak_mib'].idxmax()})",
        "report.pdf / summary.html": lambda w, t, f: (
            f"{f.get('report.pdf', 0):.1f} / {f.get('summary.html', 0):.1f} MB"
        ),
    }
    head = "| | " + " | ".join(f"{n:,} stations x {y:g} y" for n, y in cases) + " |"
    lines = [head, "|---" * (len(cases) + 1) + "|"]
    for name, cell in rows.items():
        lines.append(f"| {name} | " + " | ".join(cell(*results[c]) for c in cases) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 1000])
    ap.add_argument("--big", action="store_true", help="add 10,000 stations")
    ap.add_argument("--years", type=float, nargs="+", default=[1.0])
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--tmp", type=Path, default=None, help="directory for the runs (default: the system's)")
    args = ap.parse_args()
    sizes = sorted(set(args.sizes + ([10000] if args.big else [])))
    cases = [(n, y) for y in sorted(set(args.years)) for n in sizes]
    print(f"{stamp(__file__)}, {args.cores} cores")
    results = {}
    for n, years in cases:
        wall, table, files = run_size(n, years, args.cores, args.tmp)
        results[(n, years)] = (wall, table, files)
        target = TARGETS.get(n) if years == 1 else None
        print(
            f"\n{n} stations x {years:g} year(s), {args.cores} cores: whole run {wall:.0f} s"
            + (f" (target <= {target:.0f} s)" if target else "")
        )
        print(table.round(1).to_string())
        worst = table["peak_mib"].max()
        print(f"largest job: {worst:.0f} MiB ({table['peak_mib'].idxmax()}; limit {MEM_LIMIT_MIB} MiB)")
        print("files (MiB): " + ", ".join(f"{k} {v:.1f}" for k, v in sorted(files.items())))
    base = cases[0]
    for case in cases[1:]:
        k = (case[0] * case[1]) / (base[0] * base[1])
        t0, t1 = results[base][1], results[case][1]
        growth = pd.DataFrame(
            {
                "cpu_growth": t1["cpu_s"] / t0["cpu_s"],
                "per_station_year": t1["cpu_s"] / t0["cpu_s"] / k,
                "peak_mib_growth": t1["peak_mib"] / t0["peak_mib"],
            }
        )
        print(
            f"\ngrowth {base[0]} x {base[1]:g} y -> {case[0]} x {case[1]:g} y ({k:g}x the station-years); "
            "per_station_year 1 is linear:"
        )
        print(growth.round(2).to_string())
        print(f"whole run: {results[case][0] / results[base][0]:.2f}x")
    print("\n" + markdown(results, cases))


if __name__ == "__main__":
    main()
