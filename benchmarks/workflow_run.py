"""Benchmark: wall time and peak memory of the default `snakemake` run and of a single-station rerun.

Runs the workflow in a fresh temporary directory (after installation: the
.venv must exist), then forces one station's PSD and what depends on it: once
as a user would (the cache of the Kalman check and report pages on, so what
did not change is read back), once with the cache off (everything downstream
recomputed, as when the rerun station moves the fleet bound).
Peak memory is the largest resident set of any process of the run
(resource.getrusage of the children), MiB. Per job of the last default run: its wall time and peak memory
(Snakemake's benchmark records), and the share of it spent before its work began (the interpreter,
Snakemake's preamble and the imports) and in the work, from the job's log (tropobound.stages.runlog).
A bare `python -c "import tropobound.stages.spectra"` is timed in the same run as the per-process floor.

The normaliser is the bare kernel of issue 27, timed in the same run (before each repeat and after the
last, the median of those: the shared host's speed drifts over minutes): the
scipy FFT autocorrelation of 100 station-years at 5 minutes (one `scipy.fft.rfft`
and `irfft` of length next_fast_len(2N) per station, one worker), 0.35-0.40 s on
the quiet 2-core host the targets were set on. Each time is also printed as
``time x min(1, 0.35 s / kernel)`` (a slower host is forgiven, a faster one not credited) and compared with
its target (issue 50: default run <= 20 s, rerun <= 6 s).

Run:  .venv/bin/python benchmarks/workflow_run.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from timing import kernel_s, normaliser, stamp  # benchmarks/timing.py

ROOT = Path(__file__).resolve().parents[1]
TARGETS_S = {"default run": 20.0, "rerun": 6.0}


def run(cmd: list[str], cwd: str | None = None) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, cwd=cwd)
    return time.perf_counter() - t0


def job_table(run_dir: Path) -> list[str]:
    """Return a table of the run's jobs: wall (s) and max RSS (MiB) from the benchmark records, start-up and work."""
    import pandas as pd

    rows = []
    for log in sorted((run_dir / "logs").rglob("*.log")):
        text = log.read_text(errors="replace")
        up = re.search(r"job start-up \(interpreter, preamble, imports\): ([\d.]+) s", text)
        work = re.search(r"job work: ([\d.]+) s", text)
        name = "_".join(log.relative_to(run_dir / "logs").with_suffix("").parts)  # psd/batch_0 -> psd_batch_0
        bench = next(iter((run_dir / "results").rglob(f"benchmarks/{name}.tsv")), None)
        wall = rss = float("nan")
        if bench is not None:
            b = pd.read_csv(bench, sep="\t")
            wall, rss = float(b["s"].iloc[-1]), float(b["max_rss"].iloc[-1])
        rows.append(
            f"| {name} | {wall:.2f} | {float(up[1]) if up else float('nan'):.2f} | "
            f"{float(work[1]) if work else float('nan'):.2f} | {rss:.0f} |"
        )
    head = ["| job | wall, s | start-up (imports), s | work, s | max RSS, MiB |", "|---|---|---|---|---|"]
    return head + rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    smk = [sys.executable, "-m", "snakemake", "--snakefile", str(ROOT / "Snakefile"), "--cores", "2"]
    floor = statistics.median(run([sys.executable, "-c", "import tropobound.stages.spectra"]) for _ in range(3))
    full, rerun, cold, kernels = [], [], [], []
    jobs: list[str] = []
    for _ in range(args.repeats):
        kernels.append(kernel_s(3))  # before each repeat: the shared host's speed drifts over minutes
        with tempfile.TemporaryDirectory() as d:
            full.append(run(smk + ["--directory", d]))
            jobs = job_table(Path(d))
            # the README's command, `tropobound rerun S042`, in the run's directory
            tb = [sys.executable, "-m", "tropobound.cli", "rerun", "S042", "--snakefile", str(ROOT / "Snakefile")]
            rerun.append(run(tb, cwd=d))
            (Path(d) / "nocache.yaml").write_text("cache: {enabled: false}\n")
            cold.append(run(tb + ["--configfile", str(Path(d) / "nocache.yaml")], cwd=d))
    peak_mib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    kernels.append(kernel_s(3))
    scale, kernel_line = normaliser(kernels, "before each repeat and after")
    print(stamp(__file__))
    print(kernel_line)
    for name, times in (("default run", full), ("rerun", rerun)):
        t = statistics.median(times)
        print(f"  {name}: {t:.1f} s here, {t * scale:.1f} s normalised (target <= {TARGETS_S[name]:g} s)")
    print(f"python import floor (one process): median {floor:.2f} s")
    print(
        f"default run (100 stations x 1 year): median {statistics.median(full):.1f} s over {args.repeats} "
        f"runs; {statistics.median(full) / floor:.0f}x the import floor"
    )
    print(
        f"single-station rerun (S042's batch, fit, verify, reports): median {statistics.median(rerun):.1f} s; "
        f"{', '.join(f'{x:.1f}' for x in rerun)}"
    )
    print(f"  the same with the cache off (all downstream recomputed): median {statistics.median(cold):.1f} s")
    print(f"peak resident memory of any process: {peak_mib:.0f} MiB")
    print("the last default run's jobs:")
    print("\n".join(jobs))


if __name__ == "__main__":
    main()
