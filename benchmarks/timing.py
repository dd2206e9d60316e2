"""What every benchmark here times with: the median wall time of repeated calls."""

from __future__ import annotations

import datetime
import statistics
import subprocess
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
