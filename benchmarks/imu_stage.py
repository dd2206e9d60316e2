"""Benchmark: static IMU recordings to fitted white + FOGM + random-walk models (Section 5.2 at the paper's size).

Five synthetic 10-hour recordings at 125 Hz with six channels (135 million
samples, the paper's STIM-300 data size) are written as netCDF (not timed).
Then, each in a fresh process so that peak memory is measured on its own:

- tropobound: read every recording, turn-on bias, Welch PSD, log bins, upper
  confidence limits, Allan deviation (allantools), per-channel envelope and
  the linear-program scan over tau_G (``tropobound.stages.imu``), on 2 threads;
- baseline: ``scipy.signal.welch`` with the same segment length over the same
  arrays (read from the same files), nothing else.

Prints medians over ``--repeats`` runs, their ratio, and peak resident memory
(getrusage of the child, MiB). Targets: under 60 s and 4 GiB on 2 cores.

Run:  .venv/bin/python benchmarks/imu_stage.py [--repeats 3] [--hours 10]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

PIPELINE = """
import sys, glob, numpy as np
from tropobound.io.imu import read_imu
from tropobound.stages.imu import channel_envelope, fit_channels, spectra
specs = [spectra(read_imu(p), threads=2) for p in sorted(glob.glob(sys.argv[1] + '/*.nc'))]
env = channel_envelope(specs)
fits = fit_channels(env, np.geomspace(0.1, 1e5, 50))
assert all(f.min_margin_db >= 0 for f in fits.values())
"""

BASELINE = """
import sys, glob, xarray as xr, scipy.signal as ss, scipy.fft as sfft
for p in sorted(glob.glob(sys.argv[1] + '/*.nc')):
    x = xr.load_dataset(p)['imu'].values
    n = sfft.prev_fast_len(x.shape[0] // 4, real=True)
    for j in range(x.shape[1]):
        ss.welch(x[:, j], fs=125.0, nperseg=n, noverlap=n // 2)
"""


def measure(code: str, d: str) -> tuple[float, float]:
    """Wall seconds (interpreter start and imports included) and peak resident MiB of a fresh process."""
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:
        os.execv(sys.executable, [sys.executable, "-c", code, d])
    _, status, usage = os.wait4(pid, 0)
    if status != 0:
        raise SystemExit(f"benchmark child failed (status {status})")
    return time.perf_counter() - t0, usage.ru_maxrss / 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--hours", type=float, default=10.0)
    args = ap.parse_args()
    from tropobound.synthetic.imu import default_truth, synthetic_recording

    with tempfile.TemporaryDirectory() as d:
        for k in range(5):
            rec = synthetic_recording(f"r{k}", 500 + k, args.hours, 125.0, default_truth())
            rec.rename({"signal": "imu"}).to_netcdf(Path(d) / f"r{k}.nc")
            del rec
        n = 5 * int(round(args.hours * 3600 * 125)) * 6
        wall_p, mem_p, wall_b, mem_b = [], [], [], []
        for _ in range(args.repeats):
            for code, wall, mem in ((PIPELINE, wall_p, mem_p), (BASELINE, wall_b, mem_b)):
                w, m = measure(code, d)
                wall.append(w)
                mem.append(m)
        med = statistics.median
        print(f"IMU stage: 5 recordings x {args.hours:g} h x 125 Hz x 6 channels = {n / 1e6:.0f} million samples")
        print(
            f"tropobound (read, bias, Welch, log bins, Allan, envelope, LP scan): median {med(wall_p):.1f} s "
            f"(target < 60 s); runs {', '.join(f'{x:.1f}' for x in wall_p)}; peak {max(mem_p):.0f} MiB "
            f"(target < 4096)"
        )
        print(
            f"bare scipy.signal.welch over the same arrays (read included): median {med(wall_b):.1f} s; "
            f"peak {max(mem_b):.0f} MiB"
        )
        print(
            f"ratio tropobound / bare welch: {med(wall_p) / med(wall_b):.2f} "
            f"(per run: {', '.join(f'{a / b:.2f}' for a, b in zip(wall_p, wall_b))})"
        )
        print(json.dumps({"tropobound_s": wall_p, "welch_s": wall_b, "peak_mib": max(mem_p)}))


if __name__ == "__main__":
    main()
