"""Reading measured delays at network scale: SINEX_TRO files to residuals, time, rows a second and peak
memory per job at 10, 100 and 1,000 station-years, with growth.

    .venv/bin/python benchmarks/ztd_scale.py                    # 10, 100, 1,000 station-years, 2 cores
    .venv/bin/python benchmarks/ztd_scale.py --sizes 10 2000    # other sizes (stations x 1 year)

Each size is a synthetic network of N stations over one year at 5 minutes
(:func:`tropobound.synthetic.products.network`), written as 365 gzipped SINEX_TRO 2.00 daily files
of all its stations (:func:`~tropobound.synthetic.products.write_sinex_days`) into a temporary
directory, then read by the workflow to MOPS residuals (``snakemake residuals``: ``ztd_parse``,
``ztd_plan``, ``ztd_grid``, ``ztd_residuals``, ``ztd_rejections``) on the given cores. Printed per size:
the whole run's wall time (the DAG build included), station-years and rows a second, per rule the
summed wall and CPU time and the largest resident memory of any one job (Snakemake's ``benchmark:``
files); the normaliser, a bare :func:`pandas.read_csv` of the same numeric text on one core (one day's
file timed, times the files), and the ratio of the run's core-seconds to it; then the growth per
station-year from the smallest size and the projection to 10,000 station-years from the largest.
"""

from __future__ import annotations

import argparse
import gzip
import io
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
from timing import median_time, rule_table, stamp  # benchmarks/timing.py

from tropobound.synthetic.products import network, write_sinex_days

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = {1000: 300.0}  # 1,000 station-years on 2 cores (issue 25)
PROJECTED_10K_S = 2700.0
MEM_LIMIT_MIB = 1536


def rule_of(tsv: Path) -> str:
    return re.sub(r"(_(mops|gpt2w|saastamoinen_met))?(_\d{5})?$", "", tsv.stem)


def bare_read(path: Path) -> float:
    """Median time (s) of a bare read_csv of one file's solution lines (their numbers, colons as spaces)."""
    text = gzip.decompress(path.read_bytes())
    a = text.index(b"+TROP/SOLUTION\n") + len(b"+TROP/SOLUTION\n")
    block = text[a : text.index(b"-TROP/SOLUTION")].replace(b":", b" ")
    return median_time(lambda: pd.read_csv(io.BytesIO(block), sep=r"\s+", header=None), 3)


def run_size(n: int, cores: int, keep: Path | None) -> dict:
    with tempfile.TemporaryDirectory(dir=keep) as d:
        data = Path(d) / "sinex"
        data.mkdir()
        t0 = time.perf_counter()
        net = network(n, 365, 300.0, seed=n, start="2021-01-01")
        files = write_sinex_days(data, net)
        written = time.perf_counter() - t0
        rows = net.ztd_m.size
        del net
        bare = bare_read(files[len(files) // 2]) * len(files)
        cfg = Path(d) / "scale.yaml"
        cfg.write_text(f'ztd: {{files: ["{data}/*.TRO.gz"], models: [mops]}}\n')
        cmd = [sys.executable, "-m", "snakemake", "--snakefile", str(ROOT / "Snakefile"), "--cores", str(cores)]
        cmd += ["--directory", d, "residuals", "--configfile", str(cfg)]
        t0 = time.perf_counter()
        res = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if res.returncode != 0:
            raise SystemExit(f"run of {n} station-years failed:\n{res.stderr[-3000:]}")
        table = rule_table((Path(d) / "results" / "benchmarks").glob("*.tsv"), rule_of)
        gz_mb = sum(f.stat().st_size for f in files) / 1e6
        return {"wall": wall, "table": table, "rows": rows, "bare": bare, "written": written, "gz_mb": gz_mb}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000], help="station-years (stations x 1 year)")
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--tmp", type=Path, default=None, help="directory for the runs (default: the system's)")
    args = ap.parse_args()
    print(f"{stamp(__file__)}, {args.cores} cores")
    out = {}
    for n in sorted(set(args.sizes)):
        r = out[n] = run_size(n, args.cores, args.tmp)
        target = TARGET_S.get(n)
        print(
            f"\n{n} station-years (5 min, {r['gz_mb']:.0f} MB of gzipped SINEX, written in {r['written']:.0f} s): "
            f"{r['wall']:.1f} s"
            + (f" (target <= {target:.0f} s)" if target else "")
            + f", {n / r['wall']:.1f} station-years/s, {r['rows'] / r['wall'] / 1e6:.2f} M rows/s"
        )
        print(r["table"].round(1).to_string())
        worst = r["table"]["peak_mib"].max()
        print(f"largest job: {worst:.0f} MiB ({r['table']['peak_mib'].idxmax()}; limit {MEM_LIMIT_MIB} MiB)")
        print(
            f"bare read_csv of the same numbers on one core: {r['bare']:.1f} s; "
            f"run core-seconds / bare: {r['wall'] * args.cores / r['bare']:.2f}"
        )
    sizes = sorted(out)
    for n in sizes[1:]:
        k = n / sizes[0]
        print(
            f"growth {sizes[0]} -> {n} station-years ({k:g}x): wall {out[n]['wall'] / out[sizes[0]]['wall']:.2f}x, "
            f"CPU per station-year {out[n]['table']['cpu_s'].sum() / out[sizes[0]]['table']['cpu_s'].sum() / k:.2f}x "
            "(1 is linear)"
        )
    big = sizes[-1]
    projected = out[big]["wall"] * 10000 / big
    print(
        f"10,000 station-years projected from {big}: {projected / 60:.0f} min "
        f"(target <= {PROJECTED_10K_S / 60:.0f} min)"
    )


if __name__ == "__main__":
    main()
