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


def pytest_collection_modifyitems(items) -> None:
    """Under pytest-xdist (``--dist loadgroup``), the tests sharing the module's workflow run ``user_run``
    go to one worker, which makes that run once; the others spread over the workers."""
    for item in items:
        if "user_run" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("user_run"))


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


def cf_errors(path) -> list[str]:
    """compliance-checker's CF-1.8 errors (its high-priority failures) on one netCDF file."""
    import json
    import tempfile

    from compliance_checker.runner import CheckSuite, ComplianceChecker

    CheckSuite.load_all_available_checkers()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "report.json"
        ComplianceChecker.run_checker(
            str(path), ["cf:1.8"], 0, "normal", output_filename=str(out), output_format="json"
        )
        report = json.loads(out.read_text())["cf:1.8"]
    return [m for check in report.get("high_priorities", []) for m in check.get("msgs", [])]


def assert_cf(root) -> list[Path]:
    """Every netCDF file under ``root`` (a run's directory) passes the CF-1.8 check without errors, and is
    compressed and readable by the group like the other outputs; returns the files checked."""
    import netCDF4

    files = sorted(p for p in Path(root).rglob("*.nc") if ".snakemake" not in p.parts and p.name != "fleet.nc")
    assert files
    for p in files:
        assert cf_errors(p) == [], p
        assert p.stat().st_mode & 0o044 == 0o044, p
        with netCDF4.Dataset(p) as nc:
            assert "tropobound" in nc.getncattr("history"), p
            assert nc.getncattr("Conventions") == "CF-1.8", p
    return files


#: Tests CI may skip (``.ci/run`` prints them): each by node id, with why. Any other skip fails a CI run.
CI_ALLOWED_SKIPS = {
    "tests/test_workflow.py::test_a_users_default_resources_keep_the_per_rule_models[slurm]": (
        "the SLURM executor plugin is the cluster extra, which the test environment does not install"
    ),
}


def pytest_sessionfinish(session, exitstatus) -> None:
    """Under ``CI=true`` a skipped test that is not in :data:`CI_ALLOWED_SKIPS` fails the run, naming it."""
    import os

    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if os.environ.get("CI") != "true" or reporter is None or hasattr(session.config, "workerinput"):
        return
    for nodeid, why in CI_ALLOWED_SKIPS.items():
        reporter.write_line(f"CI: allowed to skip {nodeid}: {why}")
    unexpected = sorted({r.nodeid for r in reporter.stats.get("skipped", [])} - set(CI_ALLOWED_SKIPS))
    if unexpected:
        reporter.write_line(f"CI: {len(unexpected)} test(s) skipped outside CI_ALLOWED_SKIPS: {', '.join(unexpected)}")
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
