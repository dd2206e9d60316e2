"""Benchmark: wall time of the whole test suite (the README's `python3 dev.py test`) and of its fast lane.

Each command runs as a new user's would, in this checkout (the .venv must exist), its wall time measured
with the CPU time of all its processes (user + system, from resource.getrusage of the children: how many
of the two cores it kept busy) and the largest resident set of any one of them. The normaliser is the
bare kernel of benchmarks/workflow_run.py (the scipy FFT autocorrelation of 100 station-years, one
worker), timed before each command and after the last; each time is also printed scaled to that kernel's
0.35 s on the quiet 2-core host the targets were set on: the whole suite within 10 minutes, the fast lane
within 2. The slowest tests are pytest's own `--durations` (under load: two workers share the 2 cores).

Run:  .venv/bin/python benchmarks/test_suite.py [--repeats 1]
"""

from __future__ import annotations

import argparse
import re
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

from timing import kernel_s, normaliser, stamp  # benchmarks/timing.py

ROOT = Path(__file__).resolve().parents[1]
LANES = {"whole suite": ([], 600.0), "fast lane": (["--fast"], 120.0)}
SLOWEST = 8


def cpu_s() -> float:
    """User + system CPU time (s) of every finished child process so far."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def timed(args: list[str]) -> tuple[float, float, str]:
    """Wall and CPU time (s) of `python3 dev.py test ARGS --durations=N`, and its output; fails if a test fails."""
    cmd = [sys.executable, str(ROOT / "dev.py"), "test", *args, f"--durations={SLOWEST}"]
    cpu0, t0 = cpu_s(), time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    wall, cpu = time.perf_counter() - t0, cpu_s() - cpu0
    if res.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({res.returncode}):\n{res.stdout[-3000:]}")
    return wall, cpu, res.stdout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    kernels, runs = [], {name: [] for name in LANES}
    for _ in range(args.repeats):
        for name, (extra, _target) in LANES.items():
            kernels.append(kernel_s(3))  # before each command: the shared host's speed drifts over minutes
            runs[name].append(timed(extra))
    kernels.append(kernel_s(3))
    scale, kernel_line = normaliser(kernels, "before each command and after")
    print(stamp(__file__))
    print(kernel_line)
    for name, (_extra, target) in LANES.items():
        walls = [w for w, _c, _o in runs[name]]
        wall = statistics.median(walls)
        cores = statistics.median(c / w for w, c, _o in runs[name])
        summary = re.findall(r"^=+ (\d+ passed.*?) in ", runs[name][-1][2], re.M)
        print(
            f"  {name}: median {wall:.0f} s of {', '.join(f'{w:.0f}' for w in walls)} here, {wall * scale:.0f} s "
            f"normalised (target <= {target:.0f} s); {cores:.2f} cores busy; {summary[-1] if summary else ''}"
        )
    peak_mib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"peak resident memory of any process: {peak_mib:.0f} MiB")
    print("slowest tests of the whole suite's last run (s, two workers sharing the cores):")
    durations = runs["whole suite"][-1][2].split("slowest")[1].splitlines()[1:]
    for line in [x for x in durations if re.match(r"^\d+\.\d+s ", x)][:SLOWEST]:
        print(f"  {line}")


if __name__ == "__main__":
    main()
