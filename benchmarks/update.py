"""Benchmark: a week appended to a fitted year, against a full fit of the grown year (issue 26), 100 stations.

The default fleet (100 stations, 5-minute epochs) is written as a user's residual file of its first 358 days and
fitted by the README's command (``--config residuals=residuals.nc``). The file then grows by the last 7 days (the
same path, the whole year) and the same command runs again in the same directory: the *update*, served by that
run's cache (``results/cache``: a segment whose samples did not change keeps its spectrum and its Kalman drives).
A fresh directory fits the grown file from scratch: the *full fit*. The two models are the same to the digits
that cached segment spectra keep (1e-6: single-precision FFTs, see ``tests/unit/stages/test_stages.py``).

What an update cannot reuse, by the method: every station's segmentation and classification (the change-point
penalty, the station's correlation time, the fault scan and the instability test all read the whole record), a
segment whose samples changed (a station of one segment has only that one), the envelope, calibration and fit, and
the figures drawn from them.

Run:  .venv/bin/python benchmarks/update.py [--repeats 1]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from timing import stamp  # benchmarks/timing.py

from tropobound.synthetic.fleet import generate_fleet

ROOT = Path(__file__).resolve().parents[1]
DAYS_BEFORE = 358


def snakemake(directory: Path) -> float:
    """Run the README's command on ``directory/residuals.nc`` there; its wall time, s."""
    cmd = [sys.executable, "-m", "snakemake", "--snakefile", str(ROOT / "Snakefile"), "--cores", "2"]
    cmd += ["--directory", str(directory), "--config", "residuals=residuals.nc"]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t0


def write(ds, path: Path) -> None:
    """Write residuals one station a chunk, as a network's file would be laid out (the stages read it in place)."""
    ds = ds.transpose("station", "time")
    ds.to_netcdf(path, encoding={"residual": {"chunksizes": (1, ds.sizes["time"])}})


def model(directory: Path) -> dict:
    """The fitted model's sigma (m) and tau (s)."""
    m = json.loads((directory / "results/model/fleet_model.json").read_text())
    return {"sigma_m": m["sigma_m"], "tau_s": m["tau_s"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    year, _ = generate_fleet()
    epochs = DAYS_BEFORE * 86400 // 300  # the default fleet's 5-minute epochs
    updates, fulls = [], []
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
            a, b = Path(a), Path(b)
            write(year.isel(time=slice(0, epochs)), a / "residuals.nc")
            snakemake(a)  # the year fitted before the new week (not timed)
            write(year, a / "residuals.nc")
            updates.append(snakemake(a))
            write(year, b / "residuals.nc")
            fulls.append(snakemake(b))
            updated, fitted = model(a), model(b)
            differ = max(abs(updated[k] / fitted[k] - 1.0) for k in fitted)
    update, full = statistics.median(updates), statistics.median(fulls)
    print(stamp(__file__))
    print(
        f"100 stations, {DAYS_BEFORE} days fitted, then 7 days appended; median of {args.repeats}: "
        f"update {update:.1f} s, full fit of the grown year {full:.1f} s, ratio {update / full:.2f} (target <= 0.2)"
    )
    print(
        f"update's model against the full fit's: sigma {100 * updated['sigma_m']:.6f} and "
        f"{100 * fitted['sigma_m']:.6f} "
        f"cm, tau {updated['tau_s'] / 3600:.6f} and {fitted['tau_s'] / 3600:.6f} h: relative difference "
        f"{differ:.1e} (the cached segment spectra's single-precision FFTs, 1e-6 at most)"
    )


if __name__ == "__main__":
    main()
