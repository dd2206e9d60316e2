"""The IMU bound with and without narrow spectral lines and the lift shaped by the recordings' spread (ADIS16405).

Runs ``snakemake imu --configfile config/adis16405.yaml`` three times in temporary directories beside the project
(so the config's ``../shared`` paths resolve): Eq. 26 as the paper with a uniform lift (``imu.bound.max_lines`` 0,
``imu.bound.lift`` uniform), the lines with a uniform lift, and the defaults (lines, the spread-shaped lift); it
prints per channel: the lines taken, the white level's and the whole bound's Allan deviation at
1 s over the largest measured one, and the smallest ratio of the bound to every measured Allan deviation and to
every Welch upper limit (both >= 1: the bound holds).

Run:  .venv/bin/python benchmarks/imu_lines.py
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr
from timing import stamp  # benchmarks/timing.py

from tropobound.noise.allan import avar_white, model_avar
from tropobound.stages.imu import composite_model

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from conftest import snakemake_command  # noqa: E402

SHARED = ROOT.parent / "shared" / "data"


def run(max_lines: int, lift: str) -> tuple[dict, list[xr.Dataset]]:
    d = Path(tempfile.mkdtemp(prefix="imu_lines_", dir=ROOT.parent))
    try:
        (d / "lines.yaml").write_text(f"imu:\n  bound:\n    max_lines: {max_lines}\n    lift: {lift}\n")
        cmd = snakemake_command(
            d, "imu", "--configfile", str(ROOT / "config" / "adis16405.yaml"), str(d / "lines.yaml")
        )
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        model = json.loads((d / "results/imu/model.json").read_text())
        return model, [xr.load_dataset(d / f"results/imu/spectra/{r}.nc") for r in model["recordings"]]
    finally:
        shutil.rmtree(d, ignore_errors=True)


def rows(model: dict, spectra: list[xr.Dataset], label: str) -> list[str]:
    out, dt = [], model["sample_interval_s"]
    T = spectra[0]["tau"].values
    for c, e in model["channels"].items():
        m = composite_model(e)
        meas = np.nanmax(np.stack([s["adev"].sel(channel=c).values for s in spectra]), axis=0)
        at1 = np.exp(np.interp(0.0, np.log(T), np.log(meas)))
        bound = np.sqrt(model_avar(m, T))
        b1 = np.exp(np.interp(0.0, np.log(T), np.log(bound)))
        welch = min(
            float(np.nanmin(m.sampled_psd(s["frequency"].values, dt) / s["psd_upper"].sel(channel=c).values))
            for s in spectra
        )
        lines = ", ".join(f"{x['f0_hz']:.3g} Hz" for x in e["lines"]) or "none"
        out.append(
            f"| {c} | {label} | {lines} | {np.sqrt(avar_white(e['white_level'], 1.0)) / at1:.2f} | "
            f"{b1 / at1:.2f} | {e['sigma_G']:.3g} | {e['tau_G_s']:.3g} | {np.nanmin(bound / meas):.2f} | "
            f"{welch:.2f} |"
        )
    return out


def main() -> None:
    if not (SHARED / "imu_adis16405_calgary").exists():
        sys.exit(f"needs the shared ADIS16405 recordings, {SHARED / 'imu_adis16405_calgary'}")
    print(f"{stamp(__file__)}: ADIS16405, 4 recordings")
    print(
        "| channel | model | lines | white ADEV at 1 s / measured | bound ADEV at 1 s / measured | sigma_G | "
        "tau_G (s) | bound / measured ADEV, min | bound / Welch upper limit, min |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    runs = [
        rows(*run(0, "uniform"), "Eq. 26, uniform lift"),
        rows(*run(3, "uniform"), "lines, uniform lift"),
        rows(*run(3, "spread"), "lines, spread lift (default)"),
    ]
    for channel in zip(*runs):
        print("\n".join(channel))


if __name__ == "__main__":
    main()
