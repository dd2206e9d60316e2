"""Shared fixtures and helpers for the tropobound tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.signal as ss

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


def simulate_fogm(rng: np.random.Generator, n: int, sigma: float, tau: float, dt: float) -> np.ndarray:
    """Exact sampled FOGM (AR(1)) started in steady state."""
    phi = np.exp(-dt / tau)
    drive = rng.standard_normal(n) * sigma * np.sqrt(1 - phi**2)
    return ss.lfilter([1.0], [1.0, -phi], drive, zi=[phi * sigma * rng.standard_normal()])[0]


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20260101)


def snakemake_command(workdir, *args: str, cores: int = 2) -> list[str]:
    """The project's Snakefile run in ``workdir`` by this interpreter's Snakemake."""
    import sys

    return [
        sys.executable,
        "-m",
        "snakemake",
        "--snakefile",
        str(ROOT / "Snakefile"),
        "--cores",
        str(cores),
        "--directory",
        str(workdir),
        *args,
    ]


def requires_shared(*parts: str):
    """Skip unless ../shared/<parts> exists (CI and developers have it; a bare clone may not)."""
    path = SHARED.joinpath(*parts)
    return pytest.mark.skipif(not path.exists(), reason=f"needs {path} (the project's shared data), which is absent")
