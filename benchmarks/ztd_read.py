"""Benchmark: reading a troposphere SINEX block against a bare pandas.read_csv of the same text, in one run.

A synthetic SINEX_TRO 2.00 file (``tropobound.synthetic.products``; ``--stations`` x ``--days`` at 5 min, one
row per station and epoch: site, epoch, four parameters) is written to a temporary directory and read by
``tropobound.io.sinex.read_sinex_tro`` (the block split, the description, the solution by its fixed columns,
epochs as arrays, coordinates). The baseline is ``pandas.read_csv`` (C engine, whitespace) of the solution
block's lines alone, with no epoch conversion or checks. Prints medians of ``--repeats`` runs, rows a second
on one core, their ratio, and the reader's peak memory (tracemalloc).

Run:  .venv/bin/python benchmarks/ztd_read.py [--stations 35] [--days 100] [--repeats 5]
"""

from __future__ import annotations

import argparse
import io
import tempfile
import tracemalloc
from pathlib import Path

import pandas as pd
from timing import median_time, stamp  # benchmarks/timing.py

from tropobound.io.sinex import read_sinex_tro
from tropobound.synthetic.products import network, write_sinex_tro


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stations", type=int, default=35)
    ap.add_argument("--days", type=float, default=100.0)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        net = network(args.stations, args.days, 300.0, seed=1)
        path = write_sinex_tro(Path(tmp) / "W.TRO", net, version="2.00", sample_interval_s=300.0)
        lines = path.read_text().splitlines()
        a, b = lines.index("+TROP/SOLUTION"), lines.index("-TROP/SOLUTION")
        block = "\n".join(lines[a + 1 : b])
        rows = b - a - 1
        t_read = median_time(lambda: read_sinex_tro(path), args.repeats)
        t_bare = median_time(lambda: pd.read_csv(io.StringIO(block), sep=r"\s+", header=None), args.repeats)
        tracemalloc.start()
        read_sinex_tro(path)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    print(stamp(__file__))
    print(
        f"SINEX_TRO 2.00, {args.stations} stations x {args.days:g} days at 5 min: {rows:,} rows, "
        f"median of {args.repeats}"
    )
    print(f"  read_sinex_tro        {t_read:7.3f} s  {rows / t_read / 1e6:6.2f} M rows/s  peak {peak / 2**20:.0f} MiB")
    print(f"  bare pandas.read_csv  {t_bare:7.3f} s  {rows / t_bare / 1e6:6.2f} M rows/s")
    print(f"  ratio (reader / bare) {t_read / t_bare:7.2f}  (target <= 2, and >= 1.5 M rows/s)")


if __name__ == "__main__":
    main()
