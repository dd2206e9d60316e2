"""Coverage of the lift shaped by the units' spread against the uniform lift, by Monte Carlo with known truth.

Each population: units with a common white level and a low-frequency drift whose power varies over a decade
(log-uniform) from unit to unit, seen through chi-square(10) estimates on 40 log bins from 1 mHz to 10 Hz. The
bound is the units' envelope itself (the fit left out, so the table measures the calibration alone), lifted to
the level requested by :func:`tropobound.stages.coverage.calibrate` with :func:`~tropobound.stages.coverage.
spread_shape` and without it; 200 new units of the same population are counted under each. Prints, per level,
the share of new units lying under the bound at every bin (the level reached) and the lift at the top bin.

Run:  .venv/bin/python benchmarks/shaped_lift.py
"""

from __future__ import annotations

import numpy as np
from timing import stamp  # benchmarks/timing.py

from tropobound.stages.coverage import calibrate, spread_shape

F = np.geomspace(1e-3, 10.0, 40)
CASES = ((0.8, 30, 150), (0.9, 30, 150), (0.95, 40, 150), (0.99, 200, 30))  # level, units, populations


def units(rng: np.random.Generator, k: int) -> np.ndarray:
    drift = 10 ** rng.uniform(0, 1, size=(k, 1))
    return 1e-6 * (1 + drift * (1e-2 / F) ** 2) * rng.chisquare(10, size=(k, F.size)) / 10


def main() -> None:
    rng = np.random.default_rng(1)
    identity = lambda e: (None, e)  # noqa: E731
    print(f"{stamp(__file__)}: {len(F)} log bins, 200 new units per population")
    print(
        "| level | units | populations | reached, spread lift | reached, uniform lift | "
        "top-bin lift, spread / uniform (dB, median) |"
    )
    print("|---|---|---|---|---|---|")
    for level, n, reps in CASES:
        shaped, uniform, top = [], [], []
        for _ in range(reps):
            rows, names = units(rng, n), [str(i) for i in range(n)]
            s = calibrate(rows, names, identity, F, split="recording", coverage=level, shape=spread_shape)
            u = calibrate(rows, names, identity, F, split="recording", coverage=level)
            new, env = units(rng, 200), rows.max(axis=0)
            shaped.append(np.mean((new <= env * 10 ** (s.lift_db / 10)).all(axis=1)))
            uniform.append(np.mean((new <= env * 10 ** (u.applied_db / 10)).all(axis=1)))
            top.append((s.lift_db[-1], u.applied_db))
        t = np.median(np.array(top), axis=0)
        print(
            f"| {level:g} | {n} | {reps} | {np.mean(shaped):.3f} | {np.mean(uniform):.3f} | {t[0]:.2f} / {t[1]:.2f} |"
        )


if __name__ == "__main__":
    main()
