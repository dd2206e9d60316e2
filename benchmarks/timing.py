"""What every benchmark here times with: the median wall time of repeated calls."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Iterable
from pathlib import Path


def median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time (s) of ``repeats`` calls of ``fn``."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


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
