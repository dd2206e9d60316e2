"""What every benchmark here times with (the median wall time of repeated calls), and how its table reaches the docs.

``python benchmarks/timing.py --write NAME -- python benchmarks/SCRIPT.py [ARGS]`` runs a benchmark and writes
what it printed to ``docs/benchmarks/NAME.md`` (:func:`publish`), which the documentation includes: the one place
a figure carries its date and commit.
"""

from __future__ import annotations

import argparse
import datetime
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path


def stamp(script: str | Path) -> str:
    """A benchmark's header line, ``# benchmarks/NAME, DATE, commit HASH``: what ran, when, on which commit."""
    root = Path(__file__).resolve().parents[1]
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True)
    return f"# benchmarks/{Path(script).name}, {datetime.date.today()}, commit {commit.stdout.strip()}"


def median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time (s) of ``repeats`` calls of ``fn``."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bare_acf(x, workers: int, lags: int | None = None):
    """The bare kernel benchmarks normalise by: the FFT autocorrelation of each row of ``x`` (one
    ``scipy.fft.rfft`` and ``irfft`` of length next_fast_len(2N)), lags 0 to ``lags`` (all by default)."""
    import scipy.fft as sfft

    n = sfft.next_fast_len(2 * x.shape[-1], real=True)
    X = sfft.rfft(x, n, axis=-1, workers=workers)
    r = sfft.irfft(X * X.conj(), n, axis=-1, workers=workers)
    return r if lags is None else r[..., : lags + 1]


#: The bare kernel's time on the quiet 2-core host the workflow's and the suite's targets were set on, s.
KERNEL_REFERENCE_S = 0.35


def kernel_s(repeats: int = 5) -> float:
    """Median time of the bare kernel: the FFT autocorrelation of 100 station-years at 5 min, one worker."""
    import numpy as np

    x = np.random.default_rng(0).standard_normal((100, 105_120))
    bare_acf(x, workers=1)
    return median_time(lambda: bare_acf(x, workers=1), repeats)


def normaliser(kernels: list[float], when: str) -> tuple[float, str]:
    """The factor a time here is judged by, ``min(1, KERNEL_REFERENCE_S / kernel)`` (the targets' rule: a host
    slower than the reference is forgiven its slowness, a faster one is not credited), ``kernel`` the median of
    ``kernels`` timed ``when``; and the line that says so."""
    kernel = statistics.median(kernels)
    scale = min(1.0, KERNEL_REFERENCE_S / kernel)
    line = (
        f"bare kernel (FFT autocorrelation, 100 station-years): median {kernel:.3f} s of "
        f"{', '.join(f'{k:.3f}' for k in kernels)} ({when}); normaliser x{scale:.2f}"
    )
    return scale, line


def rule_table(tsvs: Iterable[Path], rule_of: Callable[[Path], str]):
    """Per rule, from Snakemake's ``benchmark:`` files: summed wall and CPU time (s), the largest resident
    memory of any one job (MiB) and the number of jobs."""
    import pandas as pd

    jobs = []
    for tsv in tsvs:
        b = pd.read_csv(tsv, sep="\t")
        jobs.append(
            {"rule": rule_of(tsv), "s": b["s"].iloc[0], "cpu_s": b["cpu_time"].iloc[0], "rss": b["max_rss"].iloc[0]}
        )
    return (
        pd.DataFrame(jobs)
        .groupby("rule")
        .agg(wall_s=("s", "sum"), cpu_s=("cpu_s", "sum"), peak_mib=("rss", "max"), jobs=("s", "size"))
    )


#: Where the benchmarks' tables are written for the documentation to include.
DOCS = Path(__file__).resolve().parents[1] / "docs" / "benchmarks"


def publish(name: str, text: str) -> Path:
    """Write a benchmark's output to ``docs/benchmarks/NAME.md``: its stamp line (:func:`stamp`) in italics, then
    the table as printed (a Markdown table kept as it is, anything else as preformatted text)."""
    lines = text.strip("\n").splitlines()
    head = lines[0].removeprefix("# ") if lines and lines[0].startswith("# benchmarks/") else ""
    body = lines[1:] if head else lines
    table = [x for x in body if x.strip()]
    if table and all(x.startswith("|") or x.startswith("(") for x in table):
        out = "\n".join(body).strip("\n")
    else:
        out = "```text\n" + "\n".join(body).strip("\n") + "\n```"
    path = DOCS / f"{Path(name).stem}.md"
    path.write_text((f"*{head}*\n\n" if head else "") + out + "\n")
    return path


def main(argv: list[str]) -> int:
    """``--write NAME -- CMD ...``: run a benchmark, echo its output, and publish it."""
    ap = argparse.ArgumentParser(description="run a benchmark and write its table to docs/benchmarks/NAME.md")
    ap.add_argument("--write", required=True, metavar="NAME")
    ap.add_argument("cmd", nargs=argparse.REMAINDER)
    args = ap.parse_args(argv)
    cmd = args.cmd[1:] if args.cmd[:1] == ["--"] else args.cmd
    res = subprocess.run(cmd, capture_output=True, text=True)
    sys.stdout.write(res.stdout)
    sys.stderr.write(res.stderr)
    if res.returncode == 0:
        print(f"wrote {publish(args.write, res.stdout)}")
    return res.returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
