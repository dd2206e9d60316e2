"""The whole DAG on small fleets in temporary directories: outputs, dry run, lint, single-station rerun, bad input."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr
import yaml

from conftest import (
    ROOT,
    SAME_RESULTS_TARGETS,
    assert_cf,
    assert_imu_exports,
    assert_records_valid,
    assert_same_results,
    requires_dataset,
    snakemake_command,
)
from tropobound.errors import ConfigError, InputError
from tropobound.io.products import read_station_psd
from tropobound.synthetic.fleet import generate_fleet

pytestmark = pytest.mark.workflow

SMALL = """
window: {T1_s: 21600, T2_s: 43200}
psd: {batch_size: 2, threads: 2}
synthetic: {n_stations: 5, days: 28, seed: 11}
"""


def snakemake(workdir, *args, check=True):
    """Run the workflow in ``workdir``; a run that succeeds has every record it wrote checked against its schema."""
    cmd = snakemake_command(workdir, *args)
    res = subprocess.run(cmd, capture_output=True, text=True)
    if check and res.returncode != 0:
        raise AssertionError(f"snakemake failed ({res.returncode}):\n{res.stdout}\n{res.stderr}")
    if res.returncode == 0:
        assert_records_valid(workdir)
    return res


@pytest.fixture(scope="session")
def user_run(tmp_path_factory, worker_id):
    """A user's file (in cm) run with `--directory DIR --config residuals=PATH`: made once a session, by the first
    pytest-xdist worker that needs it while the others wait on its lock, so that the tests reading it (none writes
    in it: they copy it) spread over the workers."""
    from filelock import FileLock

    root = tmp_path_factory.getbasetemp()
    root = root if worker_id == "master" else root.parent
    d, made = root / "user_run", root / "user_run.made"
    with FileLock(f"{d}.lock"):
        if not made.exists():
            shutil.rmtree(d, ignore_errors=True)  # a worker's attempt that failed
            d.mkdir()
            ds, _ = generate_fleet(seed=3, n_stations=5, days=28, storm_station=None)
            ds["residual"] = ds["residual"] * 100
            ds["residual"].attrs["units"] = "cm"
            ds.to_netcdf(d / "fleet.nc")
            (d / "small.yaml").write_text(SMALL)
            snakemake(d, "--configfile", str(d / "small.yaml"), "--config", f"residuals={d / 'fleet.nc'}")
            made.touch()
    return d


def test_outputs_follow_the_contract(user_run):
    d = user_run
    env = xr.open_dataset(d / "results/envelope.nc")
    for v in ("envelope", "bound", "envelope_station", "envelope_segment"):
        assert v in env and "long_name" in env[v].attrs
    assert env["frequency"].attrs["units"] == "Hz"
    assert env["envelope"].attrs["units"] == env["bound"].attrs["units"] == "m2 Hz-1"
    assert env.attrs["Conventions"] == "CF-1.8" and env.attrs["psd_convention"] == "two-sided"
    assert np.all(env["bound"].values >= env["envelope"].values)
    assert env["frequency"].values[0] == 0 and env["frequency"].values[-1] == pytest.approx(1 / 600)

    model = json.loads((d / "results/model/fleet_model.json").read_text())
    for key in (
        "model",
        "sigma_m",
        "tau_s",
        "window_T1_s",
        "window_T2_s",
        "psd_convention",
        "sample_interval_s",
        "n_stations",
        "n_segments",
        "min_margin_db",
        "driving_station",
        "phi",
        "q_m2",
        "provenance",
    ):
        assert key in model
    assert model["model"] == "fogm" and model["psd_convention"] == "two-sided"
    assert model["n_stations"] == 5 and model["window_T1_s"] == 21600
    assert model["phi"] == pytest.approx(np.exp(-300 / model["tau_s"]))
    assert model["q_m2"] == pytest.approx(model["sigma_m"] ** 2 * (1 - model["phi"] ** 2))
    assert model["min_margin_db"] >= 0
    assert len(model["provenance"]["input_sha256"]) == 64
    # cm were converted: a few-cm FOGM gives a bound sigma of cm, not m
    assert 0.01 < model["sigma_m"] < 0.5

    frontier = pd.read_csv(d / "results/model/frontier.csv")
    assert list(frontier.columns) == ["tau_s", "sigma_m", "chosen"] and len(frontier) == 201
    chosen = frontier[frontier["chosen"]]
    assert len(chosen) == 1 and chosen["tau_s"].iloc[0] == pytest.approx(model["tau_s"])
    # min_sigma: the chosen point is the smallest sigma of the frontier
    # (the fitted point: the offered model is lifted by the calibration to bound.coverage)
    infl = model["inflation"]
    coverage = json.loads((d / "results/model/coverage.json").read_text())
    assert infl["db"] == infl["calibration_db"] == coverage["applied_db"] >= 0 and infl["margin_db"] == 0
    assert model["coverage_requested"] == 0.95 and model["n_units"] == 5 and model["held_out"] == "station"
    # 5 stations: their largest score covers 0.05 ** (1 / 5) = 0.549 of new stations with 95 % confidence
    assert model["coverage_reached"] == coverage["coverage_reached"] == pytest.approx(0.05 ** (1 / 5))
    assert model["confidence"] == coverage["confidence"] == 0.95 and model["coverage_method"] == "largest"
    assert "cannot be supported with 0.95 confidence by 5 units" in model["warnings"][0]
    assert "has a true PSD below the bound at every frequency" in model["coverage"]["statement"]
    assert coverage["about"] == "true PSD" and 0 < coverage["noise_kept_kappa"] <= 1
    fitted = model["sigma_m"] / 10 ** (infl["db"] / 20)
    assert fitted <= frontier["sigma_m"].min() * (1 + 1e-12)
    assert chosen["sigma_m"].iloc[0] == pytest.approx(fitted, rel=1e-12)
    assert model["min_margin_db"] == pytest.approx(infl["db"], abs=1e-9)

    # one PSD file per batch (batch_size 2: S000-S001, S002-S003, S004), its segments' table, and the index
    index = pd.read_csv(d / "results/psd/stations.csv", dtype=str)
    assert list(index["station"]) == [f"S00{i}" for i in range(5)]
    assert list(index["batch"]) == ["00000", "00000", "00001", "00001", "00002"]
    assert [str(s) for s in xr.open_dataset(d / index.loc[2, "file"])["station"].values] == ["S002", "S003"]
    psd = read_station_psd(d / index.loc[2, "file"], "S002")
    assert psd["psd"].dims == ("segment", "frequency") and psd["psd"].attrs["units"] == "m2 Hz-1"
    assert psd["n_pairs"].dims == ("segment", "lag") and str(psd["station"].values) == "S002"
    assert sorted((d / "results/psd/batches").glob("*.nc")) == sorted((d / "results/psd/batches").glob("0000[0-2]*.nc"))
    segs = pd.read_csv(d / "results/segments.csv")
    assert sorted(set(segs["station"])) == [f"S00{i}" for i in range(5)]
    assert set(segs["category"]) <= {"wss", "slow", "unstable", "fault"}
    assert {
        "station",
        "segment",
        "start",
        "end",
        "category",
        "n_valid",
        "mean_m",
        "std_m",
        "correlation_time_s",
        "reason",
    } <= set(segs.columns)
    verify = json.loads((d / "results/verify/verify.json").read_text())
    assert verify["holds"] and verify["worst_ratio"] <= 1 + 1e-9
    assert verify["n_segments_checked"] >= 1
    summary = pd.read_csv(d / "results/verify/summary.csv")
    assert {"station", "segment", "output", "predicted_m2", "actual_m2", "ratio"} <= set(summary.columns)
    assert (summary["station"] == "envelope").any()
    gaps = pd.read_csv(d / "results/data/gaps.csv")
    assert (gaps["n_missing"] > 0).all()
    for log in ("validate_residuals", "fit_bound", "verify"):
        assert (d / "logs" / f"{log}.log").exists()


def test_netcdf_outputs_pass_the_cf_checker(user_run):
    """compliance-checker's CF-1.8 check, without errors, on every netCDF file a run writes."""
    checked = {p.relative_to(user_run).as_posix() for p in assert_cf(user_run)}
    assert {"results/envelope.nc", "results/psd/batches/00000.nc", "results/psd/batches/00000.summary.nc"} <= checked
    env = xr.open_dataset(user_run / "results/envelope.nc")
    assert env["envelope"].encoding["zlib"] and "_FillValue" not in env["frequency"].encoding
    assert env["margin"].attrs["units"] == "1" and "dB" in env["margin"].attrs["long_name"]


def test_the_library_call_gives_the_workflows_bound(user_run):
    """tropobound.fit_bound on the run's own file and settings, in memory: the same envelope, segments,
    held-out inflation and bound as the workflow's jobs wrote.

    To 1e-5, not exactly: the prewhitened estimator's ACF is taken by single-precision FFTs whose
    length is set by the longest lag of the segments computed together, so a station's PSD moves in
    its sixth digit with the stations batched beside it (2 per job here, all 5 in the library call).
    """
    import yaml

    import tropobound

    b = tropobound.fit_bound(xr.load_dataset(user_run / "fleet.nc"), config=yaml.safe_load(SMALL))
    model = json.loads((user_run / "results/model/fleet_model.json").read_text())
    assert b.fit.kind == model["model"]
    assert b.fit.sigma == pytest.approx(model["sigma_m"], rel=1e-5) and b.fit.tau == pytest.approx(model["tau_s"])
    assert b.inflation_db == pytest.approx(model["inflation"]["db"], rel=1e-5)
    env = xr.load_dataset(user_run / "results/envelope.nc")
    np.testing.assert_allclose(b.envelope["envelope"].values, env["envelope"].values, rtol=1e-5)
    np.testing.assert_array_equal(b.envelope["envelope_station"].values, env["envelope_station"].values)
    np.testing.assert_allclose(b.envelope["bound"].values, env["bound"].values, rtol=1e-5)
    segs = pd.read_csv(user_run / "results/segments.csv", dtype={"station": str})
    cols = ["station", "segment", "category", "in_envelope", "n_valid"]
    pd.testing.assert_frame_equal(b.segments[cols].reset_index(drop=True), segs[cols])
    # the model record, field for field: one pipeline (tropobound.stages.fleet.fit_fleet) behind both
    fit = json.loads((user_run / "results/model/fit.json").read_text())
    mine = json.loads(json.dumps(b.record))
    for rec in (fit, mine):  # where the residuals came from: the run's file, the library's array
        prov = rec["provenance"]
        prov.pop("input"), prov.pop("input_sha256"), prov["config"].pop("residuals")
    _assert_same_record(mine, fit)


def test_the_runs_exports_bound_hold_reach_the_report_and_print_from_the_command_line(user_run, tmp_path):
    """The default run's exports (rule export_model): RTKLIB's random walk and the white + random-walk pair bound the
    model everywhere and hold the Kalman check; the report lists them with their price in predicted sd; and
    `tropobound export --format rtklib --dt 30 RUN_DIR` prints RTKLIB's line and adds the FOGM's (phi, q) at 30 s."""
    model = json.loads((user_run / "results/model/fleet_model.json").read_text())
    assert_exports_bound_and_hold(user_run / "results", model)
    page = (user_run / "results/report/summary.html").read_text()
    assert "The bound in the form your filter reads" in page and "random walk (RTKLIB stats-prntrop)" in page
    assert "predicted zenith sd (cm)" in page
    d, _ = copy_of_user_run(user_run, tmp_path)
    cli = [sys.executable, "-m", "tropobound.cli", "export", "--format", "rtklib", "--dt", "45", str(d)]
    res = subprocess.run(cli, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "stats-prntrop      =" in res.stdout
    tropo = json.loads((d / "results/model/exports/troposphere.json").read_text())
    assert {1.0, 30.0, 45.0, model["sample_interval_s"]} == {x["dt_s"] for x in tropo["fogm"]["discrete"]}  # 45 added
    json_out = subprocess.run([*cli[:4], str(d)], capture_output=True, text=True)  # the default format: JSON
    assert json_out.returncode == 0 and json.loads(json_out.stdout)["troposphere"]["default"]["holds"]


def assert_exports_bound_and_hold(prefix: Path, model: dict) -> None:
    """A run's tropospheric exports: RTKLIB's random walk and the white + random-walk pair lie on or above the
    model at every frequency of a dense grid reaching far below the data's, and their Kalman checks hold."""
    from tropobound.noise.models import RandomWalk, model_from_components
    from tropobound.noise.pairs import Pair

    export = json.loads((prefix / "model/exports/troposphere.json").read_text())
    dt = model["sample_interval_s"]
    bound = model_from_components(model["components"])
    f = np.geomspace(model["frequency_band_hz"][1] * 1e-9, 0.5 / dt, 200_000)
    rw = export["forms"]["random_walk"]
    pair = export["forms"]["white_random_walk"]
    forms = {
        "rw": RandomWalk(rw["K_m_per_sqrt_s"]),
        "pair": Pair(pair["white_density_m_per_sqrt_hz"], pair["K_m_per_sqrt_s"]).model,
    }
    for name, m in forms.items():
        assert np.all(m.sampled_psd(f, dt) >= bound.sampled_psd(f, dt)), name
    assert export["holds"] and rw["kalman_check"]["holds"] and pair["kalman_check"]["holds"]
    assert rw["predicted_sd_m"] >= export["forms"]["model"]["predicted_sd_m"] * (1 - 1e-9)  # the price: never less
    assert export["forms"]["model"]["kalman_check"] is None  # the bound's own: verify/verify.json
    conf = (prefix / "model/exports/rtklib.conf").read_text()
    assert f"stats-prntrop      ={rw['K_m_per_sqrt_s']:.6e}" in conf


def _assert_same_record(a, b, where="record"):
    """``a`` and ``b`` hold the same keys, strings, integers and flags, and numbers to 1e-5 (see above)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), (where, sorted(set(a) ^ set(b)))
        for k in a:
            _assert_same_record(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same_record(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and not isinstance(b, bool):
        assert b == pytest.approx(a, rel=1e-5, abs=1e-12), where
    else:
        assert a == b, where


def _chromium() -> str:

    exe = os.environ.get("TROPOBOUND_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    if not exe:
        pytest.skip("needs Chromium for the browser test (Debian: apt-get install chromium; or TROPOBOUND_CHROMIUM)")
    pytest.importorskip("playwright.sync_api", reason="needs playwright (the test extras)")
    return exe


def test_html_report_in_a_browser(user_run, tmp_path):
    """summary.html in headless Chromium, offline: no script error, every figure drawn (images decoded,
    plotly figures rendered), every contents link has its target, and the station table sorts by margin."""
    from playwright.sync_api import sync_playwright

    page_path = user_run / "results/report/summary.html"
    n_png = len(list((user_run / "results/report/figures").glob("*.png")))
    flags = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--no-first-run"]
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=_chromium(), args=flags)
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        errors, requests = [], []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("request", lambda r: requests.append(r.url))
        page.goto(page_path.as_uri())
        page.wait_for_selector("table.dataTable")
        page.wait_for_timeout(500)
        assert errors == []
        assert all(u.startswith(("file:", "data:", "blob:")) for u in requests), requests  # opens offline
        assert page.locator("figure img").count() == n_png
        assert page.evaluate("Array.from(document.images).every(i => i.complete && i.naturalWidth > 0)")
        assert page.locator(".plotly-graph-div svg.main-svg").count() >= 3  # Figure 4, frontier, map
        missing = page.evaluate(
            "Array.from(document.querySelectorAll('nav a[href^=\"#\"]'))"
            ".map(a => a.getAttribute('href').slice(1)).filter(id => !document.getElementById(id))"
        )
        assert missing == []
        table = page.locator("[id$='stations-by-margin-to-the-bound-closest-first'] table.dataTable")
        heads = [h.inner_text().strip() for h in table.locator("thead th").all()]
        col = heads.index("smallest margin (dB)")

        def margins():
            cells = table.locator(f"tbody tr td:nth-child({col + 1})").all()
            return [float(c.inner_text()) for c in cells]

        ascending = margins()
        assert ascending == sorted(ascending)  # closest first, as written
        table.locator("thead th").nth(col).click()
        table.locator("thead th").nth(col).click()
        page.wait_for_timeout(300)
        descending = margins()
        assert descending == sorted(descending, reverse=True) and descending != ascending
        # every interactive figure has both axis titles; no page scrolls sideways at 1280 px
        untitled = page.evaluate(
            "Array.from(document.querySelectorAll('.plotly-graph-div')).filter(d => !d.querySelector('.xtitle') "
            "|| !d.querySelector('.ytitle')).length"
        )
        assert untitled == 0
        page.set_viewport_size({"width": 1280, "height": 900})
        page.wait_for_timeout(300)
        assert page.evaluate("document.documentElement.scrollWidth") <= 1280
        page.screenshot(path=str(tmp_path / "summary.png"), full_page=False)
        browser.close()
    assert page_path.stat().st_size <= 2e6  # plotly.js and the figures load from beside the page


def test_dry_run_and_lint(user_run, tmp_path):
    d, args = copy_of_user_run(user_run, tmp_path)
    res = snakemake(d, "-n", *args)
    assert "Nothing to be done" in res.stdout + res.stderr
    res = snakemake(d, "--lint", *args)
    assert "Congratulations" in res.stdout + res.stderr


def jobs_planned(out: str) -> set[str]:
    """Rule names in the "Job stats" table of a Snakemake (dry) run; empty when nothing is to be done."""
    if "Job stats" not in out:
        return set()
    table = out.split("Job stats")[1].split("total")[0]
    return {line.split()[0] for line in table.splitlines()[3:] if line.strip()} - {"all"}


def copy_of_user_run(user_run: Path, tmp_path: Path, *configfiles: str) -> tuple[Path, tuple[str, ...]]:
    """A copy of the finished user run (its outputs and Snakemake's records) and the arguments that rerun it
    there with the copy's ``configfiles`` (names) on top, on the run's own input file (a changed path would be
    a changed input set)."""

    d = tmp_path / "run"
    shutil.copytree(user_run, d, symlinks=True)
    files = [str(d / name) for name in ("small.yaml", *configfiles)]
    return d, ("--configfile", *files, "--config", f"residuals={user_run / 'fleet.nc'}")


def test_single_station_rerun_inside_a_directory_run_reruns_that_run(user_run, tmp_path):
    """The README's rerun command: inside a `snakemake --directory DIR --config residuals=mine.nc` run, a bare
    `tropobound rerun S003` reruns that station's batch on that data (the run's record), then the fleet reduction,
    the fit and what follows; no synthetic fleet appears, and the model is unchanged. An unknown station or a
    hostile id is a clear error, with nothing run. A later run on other data replaces the earlier outputs and
    says so."""
    d, _ = copy_of_user_run(user_run, tmp_path)
    record = yaml.safe_load((d / "results/run/config.yaml").read_text())
    assert record["residuals"] == str(user_run / "fleet.nc") and record["window"]["T1_s"] == 21600
    before = json.loads((d / "results/model/fleet_model.json").read_text())
    files = {p.name: p.stat().st_mtime_ns for p in (d / "results/psd/batches").glob("*.nc")}
    model_before = (d / "results/model/fleet_model.json").stat().st_mtime_ns
    cli = [sys.executable, "-m", "tropobound.cli", "rerun"]
    res = subprocess.run([*cli, "S003"], cwd=d, capture_output=True, text=True)
    out = res.stdout + res.stderr
    assert res.returncode == 0, out[-3000:]
    assert "rerunning this directory's recorded run" in res.stderr and "psd_batch" in res.stderr
    assert not (d / "resources/default_fleet.nc").exists()
    after = json.loads((d / "results/model/fleet_model.json").read_text())
    assert (after["sigma_m"], after["tau_s"]) == (before["sigma_m"], before["tau_s"])
    # S003's batch (S002, S003 with batch_size 2) reran, then the fleet reduction, the fit and what follows
    assert "station S003 is computed by results/psd/batches/00001.nc" in out
    rewritten = {p.name: p.stat().st_mtime_ns for p in (d / "results/psd/batches").glob("*.nc")}
    assert rewritten["00001.nc"] > files["00001.nc"]
    for b in ("00000.nc", "00002.nc", "00000.envelope.nc"):
        assert rewritten[b] == files[b]
    assert (d / "results/model/fleet_model.json").stat().st_mtime_ns > model_before
    planned = out.split("Job stats")[1].split("total")[0]
    assert "validate_residuals" not in planned and re.search(r"^psd_batch\s+1\s*$", planned, re.M), planned
    for bad, says in (("S999", "not in this run"), ("../x", "station")):
        res = subprocess.run([*cli, bad], cwd=d, capture_output=True, text=True)
        assert res.returncode == 1 and says in res.stderr and "Job stats" not in res.stdout

    other = tmp_path / "other.nc"
    xr.load_dataset(user_run / "fleet.nc").isel(station=[0, 1, 2]).to_netcdf(other)
    res = snakemake(
        d, "results/data/validation.json", "--configfile", str(d / "small.yaml"), "--config", f"residuals={other}"
    )
    assert f"held a run of residuals '{user_run / 'fleet.nc'}'" in res.stderr and "outputs were removed" in res.stderr
    assert not (d / "results/model").exists() and not (d / "results/psd").exists()
    assert yaml.safe_load((d / "results/run/config.yaml").read_text())["residuals"] == str(other)


def _nested(key: str, value) -> dict:
    """``{"a": {"b": value}}`` for the key ``a.b``."""
    *path, last = key.split(".")
    node: dict = {last: value}
    for part in reversed(path):
        node = {part: node}
    return node


def test_every_schema_key_is_dry_run_and_reruns_only_what_reads_it(user_run, tmp_path):
    """For every key of the schema, a Snakemake dry run of the finished run with that key edited plans
    exactly the rules whose params read it (tropobound.plan, pinned key by key in tests/unit/plan/test_plan.py) and what
    depends on their outputs: nothing else reruns. An edit the settings refuse is refused by the dry run too.
    The keys that name the input files (``residuals``, ``ztd.files``, ...) change the DAG's inputs, not params."""
    from test_plan import INPUT, RERUNS, _params, _schema_keys, edited_config

    from tropobound.config import settings
    from tropobound.plan import RULES_WITH_SETTINGS, Plan

    d, _ = copy_of_user_run(user_run, tmp_path)
    user = {**yaml.safe_load((d / "small.yaml").read_text()), "residuals": str(user_run / "fleet.nc")}
    base = settings(user)
    before = {r: _params(Plan(base), r) for r in RULES_WITH_SETTINGS}
    requests, expected_changes = [], {}
    for key, schema in _schema_keys().items():
        if RERUNS[key] is INPUT:
            continue
        config, value = edited_config(base, key, schema)
        edit = _nested(key, value)
        try:
            plan = Plan(settings(config))
            expected_changes[key] = {r for r in RULES_WITH_SETTINGS if _params(plan, r) != before[r]}
        except (ConfigError, InputError):
            expected_changes[key] = "error"
        requests.append(
            {"name": key, "configfiles": [str(d / "small.yaml")], "config": {**edit, "residuals": user["residuals"]}}
        )
    rules = {*RULES_WITH_SETTINGS, "verify"}
    plain = {"config": {"residuals": user["residuals"]}, "configfiles": [str(d / "small.yaml")]}
    requests += [{"name": "every job", **plain, "forceall": True}]
    requests += [{"name": f"force {r}", **plain, "forcerun": [r]} for r in sorted(rules)]
    (tmp_path / "requests.json").write_text(json.dumps(requests))

    res = subprocess.run(
        [
            sys.executable,
            str(ROOT / "tests" / "workflow" / "snakemake_dry_runs.py"),
            str(d),
            str(ROOT / "Snakefile"),
            str(tmp_path / "requests.json"),
            str(tmp_path / "result.json"),
        ],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    result = json.loads((tmp_path / "result.json").read_text())
    in_dag = set(result["every job"])
    downstream = {r: set(result[f"force {r}"]) if r in in_dag else set() for r in rules}  # and what reads them
    assert result["force psd_batch"] and set(result["force psd_batch"]) >= {"psd_batch", "fit_bound", "report"}
    wrong = {}
    for key, changed in expected_changes.items():
        got = result[key]
        # a rule the run did not have (bound_groups when groups are turned on) is new work where its params change
        new = set() if changed == "error" else {r for r in changed if r not in in_dag and r in got}
        want = "error" if changed == "error" else sorted(set().union(new, *(downstream[r] for r in changed)))
        if (want == "error") != str(got).startswith("error") or (want != "error" and got != want):
            wrong[key] = (want, got)
    assert not wrong, json.dumps(wrong, indent=1)
    assert len(expected_changes) >= 80
    # pinned by hand, not from the plan: how-to-run keys rerun nothing, report keys only the report and what follows
    assert result["psd.threads"] == result["imu.threads"] == []
    assert (result["cache.max_mb"], result["verify.allow_violation"]) == (["guarantee", "report"], ["guarantee"])
    assert result["report.closest_stations"] == ["guarantee", "report", "report_figures"]
    assert "fit_bound" in result["bound.tau_grid.n"]


@pytest.mark.parametrize(
    ("n", "psd_jobs", "verify_jobs"), [(10000, 40, 40)]
)  # smaller fleets: tests/unit/plan/test_plan.py
def test_batches_follow_the_fleet(tmp_path, n, psd_jobs, verify_jobs):
    """psd.batch_size auto: about n/16 stations a PSD job within [20, 256]; Kalman-check jobs of at least
    max(100, n/40) stations (a dry run: nothing is simulated)."""
    (tmp_path / "n.yaml").write_text(f"synthetic: {{n_stations: {n}}}\n")
    res = snakemake(tmp_path, "-n", "--configfile", str(tmp_path / "n.yaml"))
    counts = dict(re.findall(r"^(\w+)\s+(\d+)\s*$", res.stdout.split("Job stats")[1], re.M))
    assert (int(counts["psd_batch"]), int(counts["verify_batch"])) == (psd_jobs, verify_jobs)


@pytest.mark.parametrize("defect", ["duplicate", "units"])
def test_bad_input_fails_and_writes_nothing(tmp_path, defect):
    ds, _ = generate_fleet(seed=3, n_stations=3, days=28)
    if defect == "duplicate":
        t = ds["time"].values.copy()
        t[10] = t[9]
        ds = ds.assign_coords(time=t)
        want = "duplicate timestamps"
    else:
        ds["residual"].attrs["units"] = "inch"
        want = "unknown units 'inch'"
    ds.to_netcdf(tmp_path / "bad.nc")
    (tmp_path / "small.yaml").write_text(SMALL)
    res = snakemake(
        tmp_path,
        "--configfile",
        str(tmp_path / "small.yaml"),
        "--config",
        f"residuals={tmp_path / 'bad.nc'}",
        check=False,
    )
    assert res.returncode != 0
    log = tmp_path / "logs/validate_residuals.log"
    if defect == "duplicate":  # the time coordinate is checked while the DAG is built, before any job
        assert not log.exists() and want in res.stderr and "bad.nc" in res.stderr
    else:
        assert want in log.read_text() and "bad.nc" in log.read_text()
    produced = [p for p in (tmp_path / "results").rglob("*") if p.is_file()] if (tmp_path / "results").exists() else []
    assert all("benchmarks" in str(p) for p in produced), produced


def test_unreadable_file_is_named_before_any_job(tmp_path):
    (tmp_path / "bad.nc").write_bytes(b"garbage" * 100)
    res = snakemake(tmp_path, "--config", f"residuals={tmp_path / 'bad.nc'}", check=False)
    assert res.returncode != 0
    assert "cannot be read as netCDF" in res.stdout + res.stderr
    assert not (tmp_path / "results").exists()


@requires_dataset("suominet-arizona")
@requires_dataset("gpt-grids")
def test_real_suominet_delays_to_one_bound_per_model(tmp_path):
    """The residual stage on real data: SuomiNet ZTD 2015, MOPS and GPT2w, one bound each (the example data sets
    named as configs name them)."""
    (tmp_path / "real.yaml").write_text("""
ztd:
  files: ["dataset:suominet-arizona/P014dy_2015.plt", "dataset:suominet-arizona/SA48dy_2015.plt"]
  stations_csv: dataset:suominet-arizona/stations.csv
  models: [mops, gpt2w]
  gpt2w_grid: dataset:gpt-grids/gpt2_5w.grd
  pressure_range_hpa: {P014: [870, 1000], SA48: [910, 1000]}
""")
    files = ("model/fleet_model.json", "verify/verify.json", "model/exports/troposphere.json")
    models = [f"results/{m}/{f}" for m in ("mops", "gpt2w") for f in files]
    snakemake(tmp_path, "results/ztd/rejections.csv", *models, "--configfile", str(tmp_path / "real.yaml"))
    rej = pd.read_csv(tmp_path / "results/ztd/rejections.csv")
    assert set(rej["station"]) == {"P014", "SA48"} and "outlier" in set(rej["reason"])
    sig = {}
    for m in ("mops", "gpt2w"):
        model = json.loads((tmp_path / f"results/{m}/model/fleet_model.json").read_text())
        assert model["n_stations"] == 2 and model["sample_interval_s"] == 1800
        assert model["min_margin_db"] >= 0
        res = xr.open_dataset(tmp_path / f"results/residuals/{m}/00000.nc")
        assert res["residual"].attrs["model"] == m and res["residual"].attrs["units"] == "m"
        assert json.loads((tmp_path / f"results/{m}/verify/verify.json").read_text())["holds"]
        sig[m] = model["sigma_m"]
        assert_exports_bound_and_hold(tmp_path / f"results/{m}", model)
    assert all(0.02 < s < 0.3 for s in sig.values()), sig  # a few cm, as real residuals are
    checked = {p.relative_to(tmp_path).as_posix() for p in assert_cf(tmp_path, "results/ztd", "results/residuals")}
    assert {"results/ztd/batches/00000.nc", "results/residuals/mops/00000.nc"} <= checked  # the stages': the CF test


def test_sinex_delays_workflow(tmp_path):
    """Troposphere SINEX input written by the format: ZTD -> MOPS residuals -> bound."""
    from test_readers import SINEX

    from conftest import simulate_fogm

    rng = np.random.default_rng(8)
    days = 25
    z = 2400 + 1000 * simulate_fogm(rng, days * 288, 0.04, 4 * 3600.0, 300.0) + rng.standard_normal(days * 288)
    for d in range(days):
        rows = "".join(
            f" WTZR 20:{101 + d:03d}:{300 * i:05d} {z[d * 288 + i]:7.1f}   1.2  -0.612  0.056  0.393  0.051\n"
            for i in range(288)
        )
        (tmp_path / f"day{d:02d}.TRO").write_text(SINEX.format(rows=rows))
    (tmp_path / "sinex.yaml").write_text(
        SMALL
        + f"""
ztd:
  files: ["{tmp_path}/day*.TRO"]
  models: [mops]
"""
    )
    snakemake(tmp_path, "results/mops/model/fleet_model.json", "--configfile", str(tmp_path / "sinex.yaml"))
    model = json.loads((tmp_path / "results/mops/model/fleet_model.json").read_text())
    assert model["n_stations"] == 1 and model["sample_interval_s"] == 300
    assert 0.02 < model["sigma_m"] < 0.2


def test_reports_pdf_html_and_snakemake_report(user_run, tmp_path):
    from pypdf import PdfReader

    from tropobound.report.assemble import build_reports
    from tropobound.report.load import load_run

    d, args = copy_of_user_run(user_run, tmp_path)  # --report writes beside the run's reports
    pdf = PdfReader(d / "results/report/report.pdf")
    text = "\n".join(page.extract_text() for page in pdf.pages)
    for phrase in (
        "tropobound report",
        "The model",
        "The Kalman check",
        "HELD",
        "Segments per category",
        "Stations by margin",
        "S000",
        "Figure 4",
        "frontier",
        "window",
    ):
        assert phrase in text, phrase
    assert len(pdf.pages) >= 7
    page = (d / "results/report/summary.html").read_text()
    assert page.count("<img") >= 6 and page.count("<table") >= 4 and "S004" in page
    res = snakemake(
        d,
        "--report",
        str(d / "results/report/report.html"),
        *args,
    )
    assert (d / "results/report/report.html").stat().st_size > 10000, res.stderr
    # text from the data is escaped in HTML
    run = load_run("", d / "results")
    run.model["provenance"]["input"] = "<script>alert(1)</script>"
    out = build_reports([run], tmp_path, max_station_pages=1)
    html_text = out["html"].read_text()
    assert "<script>alert(1)</script>" not in html_text and "&lt;script&gt;" in html_text


def test_fogm_white_bound_end_to_end(user_run, tmp_path):
    """`bound.model: fogm_white` on a copy of a finished run: only the fit and what follows rerun; the model
    file records both parts, the white part is in the check, the report names the bound and compares."""
    d, args = copy_of_user_run(user_run, tmp_path, "white.yaml")
    (d / "white.yaml").write_text("bound: {model: fogm_white}\n")
    plan = jobs_planned(snakemake(d, "-n", *args).stdout)
    assert "fit_bound" in plan and not plan & {"validate_residuals"} and not any(j.startswith("psd") for j in plan)
    snakemake(d, *args)
    model = json.loads((d / "results/model/fleet_model.json").read_text())
    fogm = json.loads((user_run / "results/model/fleet_model.json").read_text())
    assert model["model"] == "fogm_white" and model["bounds"] is True
    assert [c["kind"] for c in model["components"]] == ["white", "fogm"]
    # the same envelope: the same fitted FOGM, each lifted by its own kind's calibration
    unscale = 10 ** (-model["inflation"]["db"] / 20)
    assert model["candidates"]["fogm"]["sigma_m"] * unscale == pytest.approx(
        fogm["sigma_m"] * 10 ** (-fogm["inflation"]["db"] / 20), rel=1e-12
    )
    env = xr.load_dataset(d / "results/envelope.nc")
    assert env["bound"].attrs["bound_model"] == "fogm_white" and np.all(env["bound"] >= env["envelope"])
    verify = json.loads((d / "results/verify/verify.json").read_text())
    assert verify["holds"] and verify["model"]["components"] == model["components"]
    cmp = pd.read_csv(d / "results/verify/model_comparison.csv")
    assert set(cmp["model"]) == {"fogm", "fogm_white"} and (cmp["ratio"] <= 1 + 1e-9).all()
    assert "FOGM + white bound" in (d / "results/report/summary.html").read_text()


def test_monitor_passes_its_own_data_and_names_the_three_scaled_stations(user_run, tmp_path):
    """`snakemake monitor` with the run's model deployed: on the data it was fitted on it exits 0; on a copy with
    three stations scaled by 2, `tropobound monitor MODEL` exits non-zero and exceedances.csv names those three
    and no other. The deployed model is never rewritten."""

    d, base = copy_of_user_run(user_run, tmp_path)
    deployed = tmp_path / "deployed.json"
    shutil.copy(d / "results/model/fleet_model.json", deployed)
    out = snakemake(d, "monitor", *base, f"monitor={{model: {deployed}}}")
    assert jobs_planned(out.stdout + out.stderr) == {"monitor_check", "monitor"}  # the fit's PSDs are reused
    own = pd.read_csv(d / "results/monitor/segments.csv")
    assert set(own["verdict"]) <= {"within", "fault", "unstable", "too_short"} and (own["verdict"] == "within").any()
    assert pd.read_csv(d / "results/monitor/exceedances.csv").empty
    # the library's call judges the same segments, and says the same (tropobound.stages.monitor.monitor_fleet)
    import yaml

    import tropobound

    mine = tropobound.monitor(xr.load_dataset(user_run / "fleet.nc"), deployed, config=yaml.safe_load(SMALL))
    _assert_same_record(
        json.loads(json.dumps(mine.summary)), json.loads((d / "results/monitor/summary.json").read_text())
    )
    assert mine.segments["verdict"].tolist() == own["verdict"].tolist()

    scaled = sorted(own.groupby("station")["excess_db"].max().nlargest(3).index)
    copy = xr.load_dataset(user_run / "fleet.nc")
    copy["residual"].loc[{"station": scaled}] = copy["residual"].sel(station=scaled) * 2
    copy.to_netcdf(tmp_path / "scaled.nc")
    new = tmp_path / "new"
    new.mkdir()
    cli = [sys.executable, "-m", "tropobound.cli", "monitor", str(deployed), "--snakefile", str(ROOT / "Snakefile")]
    args = ["--configfile", str(d / "small.yaml"), "--config", f"residuals={tmp_path / 'scaled.nc'}"]
    res = subprocess.run([*cli, *args], cwd=new, capture_output=True, text=True)  # the README's command
    assert res.returncode != 0, res.stderr[-2000:]
    assert f"3 EXCEED the deployed bound: {', '.join(scaled)}" in res.stderr
    table = pd.read_csv(new / "results/monitor/exceedances.csv")
    assert sorted(table["station"].unique()) == scaled
    assert (table["lower_excess_db"] > 0).all() and (table["excess_db"] > table["lower_excess_db"]).all()
    summary = json.loads((new / "results/monitor/summary.json").read_text())
    assert summary["exceeding_stations"] == scaled and not summary["passed"]
    page = (new / "results/monitor/monitor.html").read_text()
    assert "EXCEEDED" in page and all(f"Station {s}" in page for s in scaled)
    assert json.loads(deployed.read_text()) == json.loads((d / "results/model/fleet_model.json").read_text())


def test_groups_rerun_only_their_rule_and_reach_the_report(user_run, tmp_path):
    """`bound.groups` on a copy of a finished run: latitude bands rerun only the groups' rule and what follows
    (seasons the PSD jobs too, which estimate the season pieces); a band too small for the level says so and
    is offered the global bound; the report has the section."""
    d, args = copy_of_user_run(user_run, tmp_path, "groups.yaml")
    (d / "groups.yaml").write_text("bound:\n  groups: {by: season}\n")
    assert {"psd_batch", "bound_groups"} <= jobs_planned(snakemake(d, "-n", *args).stdout)
    (d / "groups.yaml").write_text("bound:\n  groups: {by: latitude, edges: [-90, 0, 90]}\n")
    assert jobs_planned(snakemake(d, "-n", *args).stdout) == {"bound_groups", "report", "guarantee"}
    snakemake(d, *args)
    rows = json.loads((d / "results/model/groups.json").read_text())
    glob = json.loads((d / "results/model/fleet_model.json").read_text())
    assert rows[0]["name"] == "global" and rows[0]["sigma_m"] == glob["sigma_m"]
    assert [r["name"] for r in rows[1:]] == [b for b in ("-90..0 deg", "0..90 deg") if b in {r["name"] for r in rows}]
    assert sum(len(r["stations"]) for r in rows[1:]) == len(rows[0]["stations"]) == 5
    for r in rows[1:]:  # at most 4 stations a band: 0.95 is out of reach
        assert r["fallback"] and r["sigma_m"] == glob["sigma_m"] and "cannot be supported" in r["warning"]
    table = pd.read_csv(d / "results/model/groups.csv")
    assert list(table["name"]) == [r["name"] for r in rows] and table["n_stations"].iloc[0] == 5
    html = (d / "results/report/summary.html").read_text()
    assert "Bounds per group" in html and "Groups on the map" in html and "offered the global bound" in html
    # without bound.groups again, the report no longer shows the groups of the earlier configuration
    assert jobs_planned(snakemake(d, "-n", *args[:2], *args[3:]).stdout) == {"report", "guarantee"}
    snakemake(d, *args[:2], *args[3:])
    assert "Bounds per group" not in (d / "results/report/summary.html").read_text()


def test_cluster_generic_run_equals_the_local_run(user_run, tmp_path):
    """profiles/cluster-generic: every job a job script started as its own process by submit.sh (as a queue
    would); the same input and settings give the same model, envelope, segments and Kalman check.

    Up to the Kalman check's summary (the reports are drawn by the same kind of job, and are tested
    on the local run)."""
    pytest.importorskip("snakemake_executor_plugin_cluster_generic")
    d = tmp_path / "cluster"
    d.mkdir()
    args = ("--configfile", str(user_run / "small.yaml"), "--config", f"residuals={user_run / 'fleet.nc'}")
    submit = f"bash {ROOT / 'profiles/cluster-generic/submit.sh'}"
    cmd = [sys.executable, "-m", "snakemake", "--snakefile", str(ROOT / "Snakefile"), "--directory", str(d), *args]
    res = subprocess.run(
        [
            *cmd,
            "--profile",
            str(ROOT / "profiles/cluster-generic"),
            "--cluster-generic-submit-cmd",
            submit,
            "--seconds-between-status-checks",  # a queue's 10 s would leave the test waiting most of its time
            "1",
            *SAME_RESULTS_TARGETS,
        ],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    # every job ran through the submit script (its output file is the proof), none locally but the light ones
    submitted = {p.name.split(".")[1] for p in (d / "logs/cluster").glob("snakejob.*.out")}
    assert {"validate_residuals", "psd_batch", "fit_bound", "verify_batch", "verify"} <= submitted
    assert_same_results(user_run / "results", d / "results")


def test_the_workflow_deployed_as_a_module_equals_the_direct_run(user_run, tmp_path):
    """The catalogue's usage: another directory's Snakefile takes the workflow as a ``module`` with the user's
    config and ``use rule * from tropobound``; the same data and settings give the user run's model, envelope,
    segments and Kalman check, and its default target plans the reports and the guarantee (the schema and every
    path resolve beside the project's Snakefile)."""
    d = tmp_path / "deploy"
    d.mkdir()
    cfg = yaml.safe_load(SMALL) | {"residuals": str(user_run / "fleet.nc")}
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    (d / "Snakefile").write_text(
        'configfile: "config.yaml"\n\n\n'
        f"module tropobound:\n    snakefile:\n        {str(ROOT / 'Snakefile')!r}\n    config:\n        config\n\n\n"
        "use rule * from tropobound\n"
    )
    exe = str(Path(sys.executable).parent / "snakemake")
    res = subprocess.run([exe, "--cores", "2", *SAME_RESULTS_TARGETS], cwd=d, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-3000:]
    assert_same_results(user_run / "results", d / "results")
    # the default target plans the rest: the reports (drawn by the same jobs as the direct run's) and the guarantee
    res = subprocess.run([exe, "-n"], cwd=d, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-3000:]
    assert {"report_figures", "report", "guarantee"} <= jobs_planned(res.stdout)


def test_an_input_chunked_by_time_is_copied_and_gives_the_same_results(user_run, tmp_path):
    """A file read in place (user_run: contiguous, station first) and the same file chunked by day, which
    validation copies one station a chunk: the same segments, envelope and Kalman check."""
    assert not (user_run / "results/data/residuals.nc").exists()
    record = json.loads((user_run / "results/data/validation.json").read_text())
    assert record["copy"] is None and record["store"] == str(user_run / "fleet.nc") and record["n_stations"] == 5
    ds = xr.load_dataset(user_run / "fleet.nc")
    ds.to_netcdf(tmp_path / "by_day.nc", encoding={"residual": {"chunksizes": (5, 288)}})
    (tmp_path / "small.yaml").write_text(SMALL)
    snakemake(
        tmp_path,
        *SAME_RESULTS_TARGETS,
        "--configfile",
        str(tmp_path / "small.yaml"),
        "--config",
        f"residuals={tmp_path / 'by_day.nc'}",
    )
    copy = xr.open_dataset(tmp_path / "results/data/residuals.nc")
    assert copy["residual"].encoding["chunksizes"] == (1, ds.sizes["time"]) and copy["residual"].attrs["units"] == "m"
    assert json.loads((tmp_path / "results/data/validation.json").read_text())["copy"] == "results/data/residuals.nc"
    assert_same_results(user_run / "results", tmp_path / "results")


IMU_SMALL = """
imu:
  synthetic: {n_recordings: 3, hours: 0.25, rate_hz: 125}
  bound: {tau_grid: {n: 12}}
  in_report: true
"""


def test_imu_target_on_the_synthetic_default(user_run, tmp_path):
    """`snakemake imu`: recordings -> spectra -> per-channel model, feasible set, figures; then the main report.

    In a copy of the module's user run: adding the ``imu`` keys reruns only what reads them (the IMU rules and
    the report), so the main report's IMU section costs no second fit.
    """
    from pypdf import PdfReader

    from tropobound.synthetic.imu import truth_psd

    run, args = copy_of_user_run(user_run, tmp_path, "imu.yaml")
    (run / "imu.yaml").write_text(IMU_SMALL)
    snakemake(run, "imu", *args)
    model = json.loads((run / "results/imu/model.json").read_text())
    assert model["psd_convention"] == "two-sided" and model["n_recordings"] == 3
    assert model["datasheet"] == "STIM300 (10 g accel)"  # not configured: the synthetic recordings name their own
    # the library's call on the same recordings and settings writes the same record (tropobound.stages.imu.fit_imu)
    import yaml

    import tropobound.imu

    config = yaml.safe_load((run / "small.yaml").read_text()) | yaml.safe_load(IMU_SMALL)
    recordings = sorted(str(p) for p in (run / "resources/imu").glob("synthetic_*.nc"))
    mine = json.loads(json.dumps(tropobound.imu.fit(recordings, config=config).record))
    for rec in (mine, model):  # what the recordings were: the library's names, the workflow's files
        rec["provenance"].pop("inputs")
    _assert_same_record(mine, model)
    assert_imu_exports(run)
    cli = [sys.executable, "-m", "tropobound.cli", "export", "--format", "kalibr", str(run)]
    res = subprocess.run(cli, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    assert yaml.safe_load(res.stdout) == yaml.safe_load((run / "results/imu/exports/kalibr.yaml").read_text())
    assert set(model["channels"]) == {f"{k}_{a}" for k in ("gyro", "accel") for a in "xyz"}
    env = xr.open_dataset(run / "results/imu/envelope.nc")
    assert np.all(env["bound"].values >= env["envelope"].values)
    truth = json.loads((run / "resources/imu/truth.json").read_text())
    f, dt = env["frequency"].values, env.attrs["sample_interval_s"]
    for c, e in model["channels"].items():
        assert e["min_margin_db"] >= 0 and e["units"] == ("rad/s" if c.startswith("gyro") else "m/s2")
        assert np.all(env["bound"].sel(channel=c).values >= truth_psd(truth["channels"][c], f, dt)), c
        assert e["discrete"]["dt_s"] == pytest.approx(0.008) and len(e["turn_on_bias"]) == 3
    feas = pd.read_csv(run / "results/imu/feasible.csv")
    assert len(feas) == 6 * 12 and feas.groupby("channel")["chosen"].sum().eq(1).all()
    text = "\n".join(p.extract_text() for p in PdfReader(run / "results/imu/report/report.pdf").pages)
    assert "inertial sensors" in text and "Figure 5" in text and "Allan" in text
    # the main report gains the IMU section; nothing upstream of the report reruns
    res = snakemake(run, *args)
    ran = jobs_planned(res.stdout + res.stderr)
    upstream = {"psd_batch", "fit_bound", "verify_batch", "validate_residuals"}
    assert "report" in ran and not ran & upstream, sorted(ran)
    text = "\n".join(p.extract_text() for p in PdfReader(run / "results/report/report.pdf").pages)
    assert "inertial sensors" in text and "Kalman check" in text
    checked = {p.relative_to(run).as_posix() for p in assert_cf(run, "results/imu", "resources/imu")}
    assert {"results/imu/envelope.nc", "resources/imu/synthetic_00.nc"} <= checked  # the main run's: the CF test


def test_imu_bad_recording_names_the_file_and_writes_no_model(tmp_path):
    t = np.arange(5000) * 0.01
    t[100] = t[99]
    pd.DataFrame({"time": t, "gyro_x [deg/s]": np.zeros(5000)}).to_csv(tmp_path / "bad.csv", index=False)
    (tmp_path / "imu.yaml").write_text(f"imu: {{recordings: ['{tmp_path}/bad.csv']}}\n")
    res = snakemake(tmp_path, "imu", "--configfile", str(tmp_path / "imu.yaml"), check=False)
    assert res.returncode != 0
    assert "bad.csv" in res.stdout + res.stderr and "duplicate time stamps" in res.stdout + res.stderr
    assert not (tmp_path / "results/imu/model.json").exists()
    assert not (tmp_path / "results/imu/spectra/bad.nc").exists()


def test_readme_report_command_as_written(tmp_path):
    """`snakemake --report results/report/report.html`, exactly as the README gives it (no --cores), after a run
    of the workflow on its default (synthetic) data, made small."""

    import yaml

    for part in ("Snakefile", "workflow", "config"):
        src = ROOT / part
        (shutil.copytree if src.is_dir() else shutil.copy)(src, tmp_path / part)
    cfg = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())
    for key, value in yaml.safe_load(SMALL).items():
        cfg[key].update(value)
    cfg["report"]["closest_stations"] = 1  # one station's page (and the fault's): the pages are tested elsewhere
    (tmp_path / "config" / "config.yaml").write_text(yaml.safe_dump(cfg))
    exe = str(Path(sys.executable).parent / "snakemake")
    run = subprocess.run([exe, "--cores", "2"], cwd=tmp_path, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-3000:]
    res = subprocess.run([exe, "--report", "results/report/report.html"], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-3000:]
    assert (tmp_path / "results/report/report.html").stat().st_size > 10000
    # the embedded default data, generated
    truth = json.loads((tmp_path / "resources/default_fleet.truth.json").read_text())
    assert len(truth["stations"]) == 5
    model = json.loads((tmp_path / "results/model/fleet_model.json").read_text())
    assert model["provenance"]["input"] == "resources/default_fleet.nc" and model["n_stations"] == 5
    assert_exports_bound_and_hold(tmp_path / "results", model)  # the embedded default's RTKLIB and pair forms
    checked = {p.relative_to(tmp_path).as_posix() for p in assert_cf(tmp_path, "resources")}  # results: the CF test
    assert "resources/default_fleet.nc" in checked  # the embedded default data, generated
    # Snakemake's report: the workflow described, each figure labelled by what it shows and its stations
    page = (tmp_path / "results/report/report.html").read_text()
    for text in ("window T1 = 21600", "Figure 4: segment PSDs, envelope and bound", "segment PSDs against the bound"):
        assert text in page, text
    pages = json.loads((tmp_path / "results/report/figures/figures.json").read_text())
    drawn = [r for r in pages if r["kind"] == "stations"]
    assert drawn and all(s in page for r in drawn for s in r["stations"])


def test_a_residuals_glob_of_several_files_runs_to_the_model(tmp_path):
    """`residuals:` a glob (the README's input form) of the stations split over two files gives a model whose
    provenance names every file and one digest of them (a glob of one file: tests/unit/plan/test_plan.py)."""
    ds, _ = generate_fleet(seed=3, n_stations=4, days=28, storm_station=None)
    parts = [ds.isel(station=slice(0, 2)), ds.isel(station=slice(2, 4))]
    for k, p in enumerate(parts):
        p.to_netcdf(tmp_path / f"part{k}.nc")
    (tmp_path / "small.yaml").write_text(SMALL + "coverage: {by_year: false}\n")
    res = snakemake(
        tmp_path,
        "results/model/fleet_model.json",  # the model and its Kalman check; the reports are tested elsewhere
        "--configfile",
        str(tmp_path / "small.yaml"),
        "--config",
        f"residuals={tmp_path / 'part*.nc'}",
    )
    assert res.returncode == 0
    model = json.loads((tmp_path / "results/model/fleet_model.json").read_text())
    assert model["bounds"] is True and model["n_stations"] == 4
    prov = model["provenance"]
    assert prov["input"] == [str(tmp_path / f"part{k}.nc") for k in range(2)] and len(prov["input_sha256"]) == 64


def _planned_resources(out: str) -> dict[str, dict[str, str]]:
    """Rule -> its jobs' resources (the last job's) from a dry run's job listing."""
    got = {}
    for block in re.split(r"\n(?=(?:local)?rule \w+:)", out):
        m = re.match(r"(?:local)?rule (\w+):", block)
        r = re.search(r"^\s+resources: (.*)$", block, re.M)
        if m and r:
            got[m.group(1)] = dict(kv.split("=", 1) for kv in r.group(1).split(", "))
    return got


@pytest.mark.parametrize("profile", ["local", "slurm"])
def test_a_users_default_resources_keep_the_per_rule_models(tmp_path, profile):
    """`--default-resources` on the command line (as Snakemake's documentation shows) replaces the profile's
    defaults, not the rules' memory and runtime models: every job keeps its own mem_mb and runtime."""
    import importlib.util

    if profile == "slurm" and importlib.util.find_spec("snakemake_executor_plugin_slurm") is None:
        pytest.skip("needs snakemake-executor-plugin-slurm (the cluster extra: pip install -e '.[cluster]')")
    base = ("-n", "-F", "--profile", str(ROOT / "profiles" / profile))
    extra = ("slurm_account=ACCOUNT", "slurm_partition=PARTITION") if profile == "slurm" else ("foo=1",)
    plain = _planned_resources(snakemake(tmp_path, *base).stdout)
    users = _planned_resources(snakemake(tmp_path, *base, "--default-resources", *extra).stdout)
    assert {"psd_batch", "verify_batch", "fit_bound", "report"} <= set(plain)
    for rule, res in plain.items():
        if rule == "all":
            continue
        assert "mem_mb" in res and "runtime" in res, rule
        assert (users[rule]["mem_mb"], users[rule]["runtime"]) == (res["mem_mb"], res["runtime"]), rule
    assert plain["psd_batch"]["mem_mb"] == "600"  # 400 MB + 4 MB per station-year, 50 stations a job


def test_an_integrity_level_on_a_fleet_of_64_states_its_tail_and_draws_its_diagnostics(tmp_path):
    """``bound.coverage: 0.9999`` on 64 synthetic stations: beyond any order statistic, so the lift is the
    generalized Pareto tail's upper limit; the model, the CLI line and the report say so, and draw its plots."""
    from pypdf import PdfReader

    from tropobound.cli import model_summaries

    (tmp_path / "tail.yaml").write_text(
        "synthetic: {n_stations: 64, days: 30}\nbound: {coverage: 0.9999}\nreport: {closest_stations: 1}\n"
    )
    snakemake(tmp_path, "--configfile", str(tmp_path / "tail.yaml"))
    model = json.loads((tmp_path / "results/model/fleet_model.json").read_text())
    assert model["coverage_method"] == "tail" and model["coverage_reached"] == 0.9999
    assert model["confidence"] == 0.95 and model["exceedance"] == pytest.approx(1e-4)
    tail = model["coverage"]["tail"]
    assert tail["n_exceedances"] == 16  # 2.5 sqrt(64) = 20, but at most a quarter of the units
    assert tail["shape"] <= 0 and tail["upper_db"] >= tail["quantile_db"]
    assert "99.99 %" in model["coverage"]["statement"] and "generalized Pareto tail" in model["coverage"]["statement"]
    assert any("heavy minority" in w for w in model["warnings"])  # what the tail's confidence was checked on
    lines = model_summaries(tmp_path / "results")
    assert "reached 99.99 % of new stations' true PSDs with 95.0 % confidence (tail" in lines[0]
    assert list((tmp_path / "results/report/figures").glob("tail_*.png"))
    text = "\n".join(p.extract_text() for p in PdfReader(tmp_path / "results/report/report.pdf").pages)
    assert "Mean excess" in text or "mean excess" in text
    # the price curve: every level from the same units, the requested one the model's, in the record, CLI, report
    curve = json.loads((tmp_path / "results/model/coverage.json").read_text())["price_curve"]
    assert [p["level"] for p in curve] == [0.95, 0.99, 0.999, 0.9999, 0.99999]
    assert [p["requested"] for p in curve] == [False, False, False, True, False]
    assert curve[3]["sigma_m"] == pytest.approx(model["sigma_m"], rel=1e-9)
    assert [p["method"] for p in curve][:2] == ["rank", "tail"] and curve[0]["sigma_m"] <= curve[-1]["sigma_m"]
    assert any(line.strip().startswith("99.999 %: sigma") for line in lines)
    assert "The price of each level" in text


def _matlab_log(path, seed: int, hours: float = 0.1, rate_hz: float = 100.0) -> None:
    """A HiPNUC-like static log as a MATLAB v5 file: ``accReading`` (N x 3, g), ``gyroReading`` (N x 3, deg/s),
    ``fs`` (Hz); accel x rounded to 1 mg, as a coarse ADC gives it (a handful of distinct values)."""
    from scipy.io import savemat

    rng = np.random.default_rng(seed)
    n = int(hours * 3600 * rate_hz)
    acc = 3e-4 * rng.standard_normal((n, 3)) + [0.0, 0.0, 1.0] + 2e-4 * rng.standard_normal(3)
    acc[:, 0] = np.round(acc[:, 0] / 1e-3) * 1e-3
    gyro = 0.05 * rng.standard_normal((n, 3)) + np.cumsum(1e-5 * rng.standard_normal((n, 3)), axis=0)
    savemat(path, {"accReading": acc, "gyroReading": gyro, "fs": rate_hz})


def test_imu_target_on_matlab_logs_draws_no_datasheet_unnamed_and_warns_of_quantisation(tmp_path):
    """`snakemake imu` on MATLAB logs with their variables named in the config (imu.mat): six channels from two
    triads, the rate read from the file; no datasheet named, none drawn or compared (the report says so); the
    quantised accel x is warned about with its step, and its bound's white part is checked against step^2/12."""
    from pypdf import PdfReader

    logs = tmp_path / "logs"
    logs.mkdir()
    for k in range(3):
        _matlab_log(logs / f"ch104_{k}.mat", seed=k)
    (tmp_path / "imu.yaml").write_text(
        f"imu:\n  recordings: ['{logs}/*.mat']\n  mat: {{variables: {{accReading: g, gyroReading: deg/s}}}}\n"
        "  bound: {tau_grid: {n: 12}}\n"
    )
    snakemake(tmp_path, "imu", "--configfile", str(tmp_path / "imu.yaml"))
    model = json.loads((tmp_path / "results/imu/model.json").read_text())
    assert set(model["channels"]) == {f"{k}_{a}" for k in ("gyro", "accel") for a in "xyz"}
    assert model["recordings"] == ["ch104_0", "ch104_1", "ch104_2"] and model["sample_interval_s"] == 0.01
    assert model["datasheet"] is None
    assert not any("datasheet" in k for e in model["channels"].values() for k in e if k != "datasheet_units")
    q = model["channels"]["accel_x"]["quantisation"]
    assert q["quantised"] and q["levels"] <= 16 and q["step"] == pytest.approx(1e-3 * 9.80665, rel=1e-9)
    assert q["noise_var_per_sample"] == pytest.approx(q["step"] ** 2 / 12)
    assert q["white_covers"] == (q["white_var_per_sample"] >= q["noise_var_per_sample"])
    assert not model["channels"]["accel_y"]["quantisation"]["quantised"]
    warned = [w for w in model["warnings"] if w.startswith("accel_x: quantised")]
    assert len(warned) == 1 and "step 0.009807 m/s2" in warned[0], model["warnings"]
    text = "\n".join(p.extract_text() for p in PdfReader(tmp_path / "results/imu/report/report.pdf").pages)
    assert "no datasheet (none named" in " ".join(text.split()) and "accel_x: quantised" in " ".join(text.split())
