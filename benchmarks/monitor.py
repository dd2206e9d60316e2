"""The monitor's false-alarm rate and power, by Monte Carlo on stations with known truth.

Stations are drawn from the deployed bound's own FOGM (sigma 5 cm, tau 1 h, 5-min epochs, up to 2 % gaps):
the worst case of a station that follows the model, its PSD on the bound everywhere. The share of such
stations the monitor flags is its false-alarm rate, which ``monitor.confidence`` states is at most
1 - confidence. The same stations with their errors scaled by 1.25, 1.5 and 2 (PSD +1.9, +3.5 and +6.0 dB)
give its power. Each station is one segment (window T1 6 h, T2 12 h) of 20, 60 or 180 days.

Run:  .venv/bin/python benchmarks/monitor.py [--stations 1000]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from timing import stamp  # benchmarks/timing.py

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from test_monitor import deployed, spectra_at_the_bound  # noqa: E402

from tropobound.stages.monitor import monitor_segments  # noqa: E402


def flagged(spectra, confidence: float) -> float:
    """The share of stations with an exceeding segment."""
    seg = monitor_segments(spectra, deployed(), confidence)
    return float(seg.groupby("station")["verdict"].apply(lambda v: (v == "exceeds").any()).mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stations", type=int, default=1000)
    args = ap.parse_args()
    print(f"{stamp(__file__)}: {args.stations} stations per row")
    print("| errors scaled by | PSD over the bound | record | flagged at confidence 0.9 | flagged at 0.99 |")
    print("|---|---|---|---|---|")
    rows = [(1.0, 20), (1.0, 60), (1.0, 180), (1.1, 60), (1.25, 20), (1.25, 60), (2.0, 20)]
    for k, (scale, days) in enumerate(rows):
        spectra = spectra_at_the_bound(args.stations, days, seed=100 + k, scale=scale)
        r90, r99 = flagged(spectra, 0.9), flagged(spectra, 0.99)
        se = [np.sqrt(r * (1 - r) / args.stations) for r in (r90, r99)]
        what = "false alarms" if scale == 1.0 else "power"
        print(
            f"| {scale:g} ({what}) | {20 * np.log10(scale):+.1f} dB | {days} days | {100 * r90:.1f} % "
            f"(se {100 * se[0]:.1f}) | {100 * r99:.1f} % (se {100 * se[1]:.1f}) |"
        )


if __name__ == "__main__":
    main()
