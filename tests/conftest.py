"""Shared fixtures and helpers for the tropobound tests."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.signal as ss
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


def simulate_fogm(rng: np.random.Generator, n: int, sigma: float, tau: float, dt: float) -> np.ndarray:
    """Exact sampled FOGM (AR(1)) started in steady state."""
    phi = np.exp(-dt / tau)
    drive = rng.standard_normal(n) * sigma * np.sqrt(1 - phi**2)
    return ss.lfilter([1.0], [1.0, -phi], drive, zi=[phi * sigma * rng.standard_normal()])[0]


def pytest_addoption(parser) -> None:
    parser.addoption(
        "--cluster",
        action="store_true",
        help="also run the tests marked cluster: a real one-node SLURM (root, Debian's packages; .ci/run runs them)",
    )


#: The test that makes the shared workflow run ``user_run`` (tests/workflow/test_workflow.py), run first.
MAKES_USER_RUN = "tests/workflow/test_workflow.py::test_outputs_follow_the_contract"


def _order(item) -> tuple[bool, bool, bool]:
    """Longest first, so that the two workers end together: the test that makes ``user_run`` (one worker makes it
    while the other starts on the rest), the workflow runs, the slow unit tests, then the rest."""
    workflow = item.nodeid.startswith("tests/workflow/")
    return item.nodeid != MAKES_USER_RUN, not workflow, item.get_closest_marker("slow") is None


def pytest_collection_modifyitems(config, items) -> None:
    """Everything under ``tests/workflow/`` is marked ``workflow``; the tests run longest first (:func:`_order`,
    the same order on every pytest-xdist worker). Without ``--cluster``, the tests marked ``cluster`` are
    deselected (not skipped)."""
    for item in items:
        if item.nodeid.startswith("tests/workflow/"):
            item.add_marker(pytest.mark.workflow)
    items.sort(key=_order)
    if not config.getoption("--cluster"):
        cluster = [item for item in items if item.get_closest_marker("cluster")]
        if cluster:
            config.hook.pytest_deselected(items=cluster)
            items[:] = [item for item in items if not item.get_closest_marker("cluster")]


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


#: The project's reference copy of each example data set in ../shared (tests and CI fill the data cache from it).
SHARED_COPIES = {
    "suominet-arizona": "suominet_arizona",
    "gpt-grids": "gpt_grids",
    "adis16405-calgary": "imu_adis16405_calgary",
    "rtklib-test": "rtklib_test",
}


def pytest_configure(config) -> None:
    """Fill the data cache (``$TROPOBOUND_DATA``, else the user's cache) with each example data set, once, in the
    controlling process (before pytest-xdist starts its workers): from ../shared where it holds the set, else by
    fetching it where its address answers (checksums verified; ``TROPOBOUND_TEST_OFFLINE=1`` never fetches), so
    that a fresh clone runs the real-data tests; a set that can be had neither way leaves its tests skipped, each
    naming the command that fetches it."""
    from tropobound import datasets
    from tropobound.errors import InputError

    if hasattr(config, "workerinput"):
        return
    for name, folder in SHARED_COPIES.items():
        if datasets.is_filled(name):
            continue
        if (SHARED / "data" / folder).is_dir():
            datasets.from_copy(name, SHARED / "data" / folder)
        elif os.environ.get("TROPOBOUND_TEST_OFFLINE") != "1" and _answers(datasets.DATASETS[name]):
            try:
                datasets.fetch(name)
            except InputError as exc:  # the address answered but the fetch failed: its tests skip, saying why
                print(f"tropobound tests: data set {name} not fetched: {exc}", file=sys.stderr)


def _answers(ds, timeout_s: float = 5.0) -> bool:
    """Whether the data set's first file's address answers a HEAD request with success within ``timeout_s``."""
    import requests

    try:
        return requests.head(ds.upstream(sorted(ds.files)[0]), timeout=timeout_s, allow_redirects=True).ok
    except requests.RequestException:
        return False


def dataset_file(name: str, file: str) -> Path:
    """A file of example data set ``name`` in the data cache (:mod:`tropobound.datasets`)."""
    from tropobound import datasets

    return datasets.cache_dir() / name / file


def requires_dataset(name: str):
    """Skip unless the data cache holds example data set ``name`` (filled from ../shared, or fetched)."""
    from tropobound import datasets

    return pytest.mark.skipif(
        not datasets.is_filled(name), reason=f"needs the {name} data set: tropobound data fetch {name}"
    )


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


def assert_cf(root, *parts: str) -> list[Path]:
    """The netCDF files a run wrote under ``root`` (a run's directory; only its ``parts``, if given) pass the
    CF-1.8 check without errors, one file of each kind (the same name but for its digits: PSD batch ``00000.nc``
    stands for ``00001.nc``, written by the same code); every one is readable by the group and says in its
    history that tropobound wrote it. Returns the files given to the CF check."""
    import re

    import netCDF4

    tops = [Path(root).joinpath(p) for p in parts] or [Path(root)]
    files = sorted(p for top in tops for p in top.rglob("*.nc") if ".snakemake" not in p.parts and p.name != "fleet.nc")
    assert files
    kinds: dict[str, Path] = {}
    for p in files:
        kinds.setdefault(re.sub(r"\d", "#", p.relative_to(root).as_posix()), p)
        assert p.stat().st_mode & 0o044 == 0o044, p
        with netCDF4.Dataset(p) as nc:
            assert "tropobound" in nc.getncattr("history"), p
            assert nc.getncattr("Conventions") == "CF-1.8", p
    for p in kinds.values():
        assert cf_errors(p) == [], p
    return list(kinds.values())


#: Tests CI may skip (``.ci/run`` prints them): each by node id, with why. Any other skip fails a CI run.
CI_ALLOWED_SKIPS: dict[str, str] = {}


def pytest_sessionfinish(session, exitstatus) -> None:
    """Under ``CI=true`` a skipped test that is not in :data:`CI_ALLOWED_SKIPS` fails the run, naming it."""
    import os

    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if os.environ.get("CI") != "true" or reporter is None or hasattr(session.config, "workerinput"):
        return
    for nodeid, why in CI_ALLOWED_SKIPS.items():
        reporter.write_line(f"CI: allowed to skip {nodeid}: {why}")
    if not CI_ALLOWED_SKIPS:
        reporter.write_line("CI: no test is allowed to skip (CI_ALLOWED_SKIPS is empty)")
    unexpected = sorted({r.nodeid for r in reporter.stats.get("skipped", [])} - set(CI_ALLOWED_SKIPS))
    if unexpected:
        reporter.write_line(f"CI: {len(unexpected)} test(s) skipped outside CI_ALLOWED_SKIPS: {', '.join(unexpected)}")
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def without_history(path):
    """A netCDF output loaded without its CF ``history`` (the time it was written)."""
    ds = xr.load_dataset(path)
    assert ds.attrs.pop("history").split()[1] == "tropobound"
    return ds


#: What :func:`assert_same_results` compares, as Snakemake targets (a run made for the comparison stops there).
SAME_RESULTS_TARGETS = ("results/model/fleet_model.json", "results/verify/summary.csv")


def assert_same_results(a: Path, b: Path) -> None:
    """Two runs' ``results/`` hold the same model, envelope (but for its history), segments and Kalman check."""
    ma, mb = (json.loads((r / "model/fleet_model.json").read_text()) for r in (a, b))
    assert (ma["sigma_m"], ma["tau_s"], ma["bounds"]) == (mb["sigma_m"], mb["tau_s"], mb["bounds"])
    xr.testing.assert_identical(*(without_history(r / "envelope.nc") for r in (a, b)))
    for table in ("segments.csv", "verify/summary.csv"):
        pd.testing.assert_frame_equal(pd.read_csv(a / table), pd.read_csv(b / table))


def assert_records_valid(workdir) -> list[Path]:
    """Every record a run wrote (``results/[{model}/]`` files of :data:`tropobound.records.RECORDS`) validates
    against its JSON Schema as shipped in the package; returns the files checked."""
    import jsonschema

    from tropobound.records import RECORDS, SCHEMA_DIR

    checked = []
    results = Path(workdir) / "results"
    for rel, kind in RECORDS.items():
        schema = json.loads((SCHEMA_DIR / f"{kind.__name__}.schema.json").read_text())
        for path in [results / rel, *results.glob(f"*/{rel}")]:
            if path.exists():
                jsonschema.validate(json.loads(path.read_text()), schema)
                checked.append(path)
    return checked


def assert_imu_exports(run: Path) -> None:
    """`snakemake imu`'s exports: kalibr.yaml and vins_fusion.yaml load as YAML with the tools' keys; each kind's
    pair lies on or above every channel's bound at every frequency; the strapdown check holds on the envelope and
    every recording."""
    import yaml
    from test_export import assert_pairs_bound_the_channels

    from tropobound.stages.export import KALIBR_KEYS, VINS_KEYS

    out = run / "results/imu/exports"
    kalibr = yaml.safe_load((out / "kalibr.yaml").read_text())
    vins = yaml.safe_load((out / "vins_fusion.yaml").read_text())
    assert {k for p in KALIBR_KEYS.values() for k in p} <= set(kalibr)
    assert set(vins) == {k for p in VINS_KEYS.values() for k in p}
    record = json.loads((out / "imu_noise.json").read_text())
    model = json.loads((run / "results/imu/model.json").read_text())
    assert_pairs_bound_the_channels(model, xr.load_dataset(run / "results/imu/envelope.nc"), record)
    checks = pd.read_csv(out / "kalman_check.csv")
    assert record["holds"] and (checks.loc[checks["design"] == "export", "ratio"] <= 1 + 1e-9).all()
    assert set(checks["source"]) - {"envelope"} == set(model["recordings"])
