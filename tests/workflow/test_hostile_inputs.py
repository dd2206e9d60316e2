"""Inputs a hostile (or careless) user would try: each is a clear error, writes nothing outside the run
directory, and leaves no partial result; a cache entry is never code and never trusted unchecked.

The workflow cases run Snakemake on a three-station fleet in ``tmp/run`` beside a decoy directory
``tmp/outside`` holding a file an attack would overwrite or delete; the whole tree outside the run
directory is listed (name, size, mode, mtime) before and after every run.
"""

from __future__ import annotations

import fcntl
import gzip
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from conftest import ROOT, snakemake_command
from tropobound import cache
from tropobound.config import check_config, check_window
from tropobound.errors import ConfigError, InputError
from tropobound.ids import check_ids, id_path
from tropobound.io.files import read_table, write_netcdf
from tropobound.io.imu import read_imu, recording_name
from tropobound.io.residuals import open_residuals
from tropobound.io.ztd import read_plt, read_sinex_tro
from tropobound.stages.gridding import suominet_fleet
from tropobound.synthetic.fleet import generate_fleet
from tropobound.synthetic.imu import default_truth, synthetic_recording

SMALL = """
window: {T1_s: 21600, T2_s: 43200}
psd: {batch_size: 3, threads: 1}
synthetic: {n_stations: 3, days: 14, seed: 11}
"""


# -- harness -------------------------------------------------------------------------------------------


def listing(root: Path, skip: Path) -> dict:
    """Every path under ``root`` but ``skip``: size, mode and modification time."""
    out = {}
    for p in root.rglob("*"):
        if p == skip or skip in p.parents:
            continue
        st = p.lstat()
        out[str(p.relative_to(root))] = (st.st_size, st.st_mode, st.st_mtime_ns)
    return out


@pytest.fixture
def world(tmp_path):
    """``run`` (the run directory), ``outside`` (a decoy with a victim file), ``inputs``."""
    for d in ("run", "outside", "inputs"):
        (tmp_path / d).mkdir()
    (tmp_path / "outside" / "victim.nc").write_text("precious")
    os.chmod(tmp_path / "outside" / "victim.nc", 0o644)
    (tmp_path / "run" / "small.yaml").write_text(SMALL)
    return tmp_path


def snakemake(workdir: Path, *args: str, config: str = "") -> subprocess.CompletedProcess:
    """Snakemake on ``small.yaml`` and, with ``config``, YAML merged over it."""
    files = [str(workdir / "small.yaml")]
    if config:
        (workdir / "extra.yaml").write_text(config)
        files.append(str(workdir / "extra.yaml"))
    cmd = snakemake_command(workdir, *args, "--configfile", *files)
    return subprocess.run(cmd, capture_output=True, text=True)


def results_left(run: Path) -> list[str]:
    """Files a failed run left under results/ (benchmark records of jobs that succeeded excepted)."""
    res = run / "results"
    return (
        sorted(str(p.relative_to(run)) for p in res.rglob("*") if p.is_file() and "benchmarks" not in p.parts)
        if res.exists()
        else []
    )


def all_text(run: Path, res: subprocess.CompletedProcess) -> str:
    logs = (
        "".join(p.read_text(errors="replace") for p in (run / "logs").rglob("*.log")) if (run / "logs").exists() else ""
    )
    return res.stdout + res.stderr + logs


def hostile(world: Path, *args: str, want: str | list[str], config: str = "") -> str:
    """Run the workflow expecting failure: the error says ``want``, nothing changed outside, nothing partial."""
    run = world / "run"
    before = listing(world, run)
    res = snakemake(run, *args, config=config)
    text = all_text(run, res)
    assert res.returncode != 0, text[-3000:]
    for w in [want] if isinstance(want, str) else want:
        assert w in text, f"{w!r} not in:\n{text[-4000:]}"
    assert listing(world, run) == before, "something outside the run directory changed"
    assert (world / "outside" / "victim.nc").read_text() == "precious"
    assert results_left(run) == []
    return text


def fleet_file(world: Path, ids=None, name="fleet.nc", scale=1.0, units="m", days=14, **kw) -> Path:
    ds, _ = generate_fleet(seed=3, n_stations=3 if ids is None else len(ids), days=days, storm_station=None, **kw)
    if ids is not None:
        ds = ds.assign_coords(station=("station", np.array(ids, dtype=object)))
    ds["residual"] = ds["residual"] * scale
    ds["residual"].attrs["units"] = units
    path = world / "inputs" / name
    ds.to_netcdf(path)
    return path


# -- station ids -----------------------------------------------------------------------------------------

BAD_IDS = {
    "parent": "../../outside/victim",
    "deep_parent": "../../../../elsewhere/name",
    "absolute": "/tmp/absolute/victim",
    "empty": "",
    "long": "S" * 300,
    "braces": "{a}",
    "markup": "<tag>",
    "newline": "a\nb",
    "hidden": ".hidden",
    "option": "-rf",
    "space": "A B",
    "dollar": "$HOME",
}


@pytest.mark.parametrize("case", sorted(BAD_IDS))
def test_bad_station_id_is_refused_by_the_grammar(tmp_path, case):
    with pytest.raises(InputError, match="is refused: ids must be letters, digits") as info:
        check_ids(["S001", BAD_IDS[case]], tmp_path / "fleet.nc")
    assert str(tmp_path / "fleet.nc") in str(info.value)


def test_good_ids_and_case_collisions():
    assert check_ids(["S001", "ab_c-1.2", "_x", "9" * 64], "f") == ["S001", "ab_c-1.2", "_x", "9" * 64]
    with pytest.raises(InputError, match="differ only in case"):
        check_ids(["ABCD", "abcd"], "f")
    with pytest.raises(InputError, match="no stations"):
        check_ids([], "f")
    with pytest.raises(InputError, match="not UTF-8"):
        check_ids([b"\xff\xfe"], "f")


def test_id_path_stays_inside(tmp_path):
    assert id_path(tmp_path, "S001", ".nc") == tmp_path / "S001.nc"
    for bad in ("../x", "/etc/passwd", ".."):
        with pytest.raises(InputError):
            id_path(tmp_path, bad, ".nc")


@pytest.mark.workflow
@pytest.mark.parametrize("case", ["parent", "absolute", "empty", "long", "braces", "markup", "newline"])
def test_hostile_station_ids_stop_the_run_before_any_job(world, case):
    ids = ["S000", "S001", BAD_IDS[case]]
    path = fleet_file(world, ids)
    text = hostile(world, "--config", f"residuals={path}", want=[str(path), "is refused: ids must be"])
    assert not (world / "run" / "results").exists()
    assert "Select jobs to execute" not in text


@pytest.mark.workflow
def test_case_collision_and_empty_station_dimension(world):
    path = fleet_file(world, ["ABC1", "abc1", "S002"])
    hostile(world, "--config", f"residuals={path}", want="differ only in case")
    ds = xr.load_dataset(path).isel(station=slice(0, 0))
    empty = world / "inputs" / "empty.nc"
    ds.to_netcdf(empty, unlimited_dims=["station"])  # netCDF4 cannot chunk a fixed zero-length dimension
    hostile(world, "--config", f"residuals={empty}", want=[str(empty), "no stations: the station dimension is empty"])


# -- magnitudes ---------------------------------------------------------------------------------------------


def test_plausibility_of_residuals(tmp_path):
    ds, _ = generate_fleet(seed=3, n_stations=2, days=14, storm_station=None)
    ds["residual"].attrs["units"] = "m"

    def check(scale, units="m"):
        d = ds.copy(deep=True)
        d["residual"] = d["residual"] * scale
        d["residual"].attrs["units"] = units
        d.to_netcdf(tmp_path / "f.nc")
        return open_residuals(tmp_path / "f.nc")

    with pytest.raises(InputError, match=r"beyond validation.max_abs_m = 3 m.*units") as info:
        check(1e6)  # a megametre "residual"
    assert info.value.station == "S000"
    with pytest.raises(InputError, match="beyond validation.max_abs_m"):
        check(1000.0)  # millimetres labelled "m"
    d = ds.copy(deep=True)  # a spread of 1 m within the 3 m ceiling
    d["residual"] = xr.ones_like(d["residual"]) * np.where(np.arange(d.sizes["time"]) % 2, 1.2, -1.2)
    d["residual"].attrs["units"] = "m"
    d.to_netcdf(tmp_path / "g.nc")
    with pytest.raises(InputError, match="robust standard deviation 1.779 m .* exceeds validation.max_robust_sd_m"):
        open_residuals(tmp_path / "g.nc")
    for units in ("cm", "mm"):  # issue 30: metres labelled cm or mm, read 100 or 1000 times too small
        d = ds.copy(deep=True)
        d["residual"].attrs["units"] = units
        d.to_netcdf(tmp_path / f"{units}.nc")
        with pytest.raises(InputError, match=r"below validation.min_robust_sd_m = 3 mm.*labelled cm or mm") as info:
            open_residuals(tmp_path / f"{units}.nc")
        assert info.value.station == "S000"
    assert "plausibility_warnings" not in check(1.0).attrs


@pytest.mark.workflow
def test_megametre_residuals_stop_the_run_at_validation(world):
    path = fleet_file(world, scale=1e6)
    hostile(world, "--config", f"residuals={path}", want=[str(path), "station S000", "validation.max_abs_m"])
    res = snakemake(world / "run", "--config", f"residuals={path}")
    assert "Traceback (most recent call last)" not in res.stdout + res.stderr  # the message alone; the log has it
    log = (world / "run" / "logs" / "validate_residuals.log").read_text()
    assert "InputError" in log and "Traceback (most recent call last)" in log


def test_every_third_sample_valid_is_refused_at_validation(tmp_path):
    ds, _ = generate_fleet(seed=3, n_stations=2, days=28, storm_station=None)
    x = ds["residual"].values.copy()
    x[1, np.arange(x.shape[1]) % 3 != 0] = np.nan
    ds["residual"] = (("station", "time"), x, {"units": "m"})
    ds.to_netcdf(tmp_path / "f.nc")
    with pytest.raises(InputError, match="no pair of valid samples at lag 1 .300 s.") as info:
        open_residuals(tmp_path / "f.nc", min_valid=1440, max_lag=144)
    assert info.value.station == "S001"


# -- settings -------------------------------------------------------------------------------------------------


def base_config() -> dict:
    import yaml
    from snakemake.utils import validate

    cfg = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())
    validate(cfg, str(ROOT / "workflow" / "schemas" / "config.schema.json"))
    return cfg


@pytest.mark.parametrize(
    "edit, key, text",
    [
        (lambda c: c["window"].update(T1_s=7200, T2_s=7200), "window.T2_s", "must exceed T1"),
        (lambda c: c["window"].update(T1_s=1, T2_s=2), "window.T1_s", "fewer than 4 samples"),
        (lambda c: c["bound"]["tau_grid"].update(min_s=1e6, max_s=600), "bound.tau_grid", "must be below max_s"),
        (lambda c: c["bound"].update(tau_criterion="fixed"), "bound.tau_s", "needs tau_s"),
        (lambda c: c["bound"].update(tau_s=3600.0), "bound.tau_s", "tau_criterion is 'min_sigma'"),
        (lambda c: c["imu"]["bound"]["tau_grid"].update(min_s=10, max_s=1), "imu.bound.tau_grid", "below max_s"),
        (lambda c: c.update(residuals="/data/{station}.nc"), "residuals", "braces"),
    ],
)
def test_inconsistent_settings_name_the_key(edit, key, text):
    cfg = base_config()
    edit(cfg)
    with pytest.raises(ConfigError, match=text) as info:
        check_config(cfg)
    assert info.value.key == key and f"config {key}:" in str(info.value)


def test_window_against_the_data_interval():
    check_window(64800, 129600, 1800.0)
    with pytest.raises(ConfigError, match="window.T1_s: T1 = 1 s spans fewer than 4 samples of 1800 s"):
        check_window(1, 2, 1800.0)


@pytest.mark.workflow
@pytest.mark.parametrize(
    "setting, text",
    [
        ("window: {T1_s: 43200, T2_s: 21600}", "config window.T2_s"),
        ("bound: {tau_grid: {min_s: 100000, max_s: 600}}", "config bound.tau_grid"),
        ("bound: {tau_criterion: fixed}", "config bound.tau_s: tau_criterion 'fixed' needs tau_s"),
    ],
)
def test_bad_settings_stop_the_run_before_any_job(world, setting, text):
    hostile(world, config=setting, want=text)
    assert not (world / "run" / "results").exists() and not (world / "run" / "resources").exists()


@pytest.mark.workflow
def test_short_window_on_a_user_file_is_refused_before_any_job(world):
    path = fleet_file(world)
    hostile(
        world,
        "--config",
        f"residuals={path}",
        config="window: {T1_s: 1, T2_s: 2}",
        want="config window.T1_s: T1 = 1 s spans fewer than 4 samples of 300 s",
    )
    assert not (world / "run" / "results").exists()


# -- the exit status carries the guarantee ---------------------------------------------------------------------

# a lag range far too short for the fleet's correlation times, and the fitted bound as it is (no lift)
BROKEN = "window: {T1_s: 1200, T2_s: 2400}\ncache: {enabled: false}\nbound: {coverage: null}\n"


@pytest.mark.workflow
def test_a_broken_kalman_check_fails_the_run_unless_allowed(world):
    run = world / "run"
    before = listing(world, run)
    res = snakemake(run, config=BROKEN)
    text = all_text(run, res)
    assert res.returncode != 0
    assert "GuaranteeBroken" in text and "verify.allow_violation" in text
    model = json.loads((run / "results/model/fleet_model.json").read_text())
    assert model["bounds"] is False and "Kalman check broken" in model["bounds_reason"]
    assert model["kalman_check"]["worst_ratio"] > 1
    assert json.loads((run / "results/verify/verify.json").read_text())["holds"] is False
    assert not (run / "results/guarantee.json").exists()
    assert "NO: Kalman check broken" in (run / "results/report/summary.html").read_text()
    assert listing(world, run) == before

    res = snakemake(run, config=BROKEN + "verify: {allow_violation: true}\n")
    assert res.returncode == 0, all_text(run, res)[-3000:]
    record = json.loads((run / "results/guarantee.json").read_text())
    assert record["runs"]["default"]["bounds"] is False and record["allow_violation"] is True
    assert "accepted by verify.allow_violation" in record["warnings"][0]


def test_guarantee_record():
    from tropobound.errors import GuaranteeBroken
    from tropobound.stages.guarantee import guarantee, verdict

    rec = {
        "holds": False,
        "worst_ratio": 2.34,
        "ratio_tolerance": 1e-9,
        "n_segments_checked": 3,
        "where": {"station": "S1", "segment": 0, "filter": "gnss", "output": "up"},
        "worst_tropo_ratio": 3.0,
    }
    m = verdict({"sigma_m": 0.1}, rec)
    assert m["bounds"] is False and "2.34 > 1 at station S1 segment 0" in m["bounds_reason"]
    with pytest.raises(GuaranteeBroken, match="run mops: Kalman check broken"):
        guarantee({"mops": m})
    assert guarantee({"mops": m}, allow_violation=True)["warnings"]
    ok = verdict({"sigma_m": 0.1}, {**rec, "holds": True, "worst_ratio": 0.9})
    assert guarantee({"default": ok})["runs"]["default"]["bounds"] is True


# -- the cache ----------------------------------------------------------------------------------------------------


def _covariance(a: np.ndarray, scale: float = 1.0) -> tuple[np.ndarray, int]:
    return np.outer(a, a) * scale, a.size


def _entry(root: Path) -> Path:
    (meta,) = list(root.glob("*/*/entry.json"))
    return meta.parent


class Evil:
    def __reduce__(self):
        return (Path.write_text, (Path(os.environ["TB_PWNED"]), "pwned"))


def test_cache_never_unpickles_and_rejects_forged_entries(tmp_path, monkeypatch, caplog):
    import pickle

    calls = []

    def counted(a):
        calls.append(1)
        return _covariance(a)

    counted.__module__ = "tropobound.kalman"
    root = tmp_path / "cache"
    f = cache.memoize(counted, root)
    a = np.arange(4.0)
    truth = f(a)
    assert len(calls) == 1 and np.array_equal(f(a)[0], truth[0]) and len(calls) == 1
    entry = _entry(root)
    assert oct(root.stat().st_mode & 0o777) == "0o700" and oct((root / ".key").stat().st_mode & 0o777) == "0o600"
    assert all(p.stat().st_mode & 0o077 == 0 for p in entry.iterdir())

    # 1. a pickle planted in place of the array: never unpickled, the entry is recomputed
    monkeypatch.setenv("TB_PWNED", str(tmp_path / "pwned"))
    arr = next(p for p in entry.iterdir() if p.suffix == ".npy")
    arr.write_bytes(pickle.dumps(Evil()))
    np.save(tmp_path / "evil.npy", np.array([Evil()], dtype=object), allow_pickle=True)
    assert np.array_equal(f(a)[0], truth[0]) and len(calls) == 2
    assert not (tmp_path / "pwned").exists()
    assert "failed its check" in caplog.text

    # 2. a well-formed forged entry (covariance scaled by 0.01, digests recomputed) without the key
    entry = _entry(root)
    arr = next(p for p in entry.iterdir() if p.suffix == ".npy")
    forged = np.load(arr) * 0.01
    np.save(arr, forged, allow_pickle=False)
    meta = json.loads((entry / "entry.json").read_text())
    import hashlib

    meta["parts"][arr.name] = hashlib.sha256(arr.read_bytes()).hexdigest()
    (entry / "entry.json").write_text(json.dumps(meta))
    assert np.array_equal(f(a)[0], truth[0]) and len(calls) == 3

    # 3. an object array with a consistent HMAC (made with the real key) is still not unpickled
    entry = _entry(root)
    arr = next(p for p in entry.iterdir() if p.suffix == ".npy")
    arr.write_bytes((tmp_path / "evil.npy").read_bytes())
    meta = json.loads((entry / "entry.json").read_text())
    meta["parts"][arr.name] = hashlib.sha256(arr.read_bytes()).hexdigest()
    meta["hmac"] = cache._Store(root)._mac(entry.name, meta)
    (entry / "entry.json").write_text(json.dumps(meta))
    assert np.array_equal(f(a)[0], truth[0]) and len(calls) == 4
    assert not (tmp_path / "pwned").exists()


def test_cache_key_file_readable_by_others_is_not_trusted(tmp_path, caplog):
    root = tmp_path / "cache"
    cache.memoize(_covariance, root)
    os.chmod(root / ".key", 0o644)
    f = cache.memoize(_covariance, root)
    assert f is _covariance and "not a private file" in caplog.text


def test_cache_key_follows_the_modules_the_function_imports(tmp_path, monkeypatch):
    assert "tropobound.noise.models" in cache.module_closure("tropobound.noise.kalman")
    assert "tropobound.spectral.window" in cache.module_closure("tropobound.report.figures")
    pkg = tmp_path / "tbfake"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "top.py").write_text("from tbfake.mid import g\n\ndef f(x):\n    return g(x)\n")
    (pkg / "mid.py").write_text("from . import leaf\n\ndef g(x):\n    return leaf.h(x)\n")
    (pkg / "leaf.py").write_text("def h(x):\n    return x\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert cache.module_closure("tbfake.top") == ("tbfake", "tbfake.leaf", "tbfake.mid", "tbfake.top")
    before = cache.source_key("tbfake.top")
    (pkg / "leaf.py").write_text("def h(x):\n    return 2 * x\n")  # a module two imports away changes
    cache.module_closure.cache_clear()
    assert cache.source_key("tbfake.top") != before


@pytest.mark.workflow
def test_cache_dir_outside_the_run_directory_warns(world):
    run = world / "run"
    res = snakemake(run, "-n", config=f"cache: {{dir: '{world / 'shared_cache'}'}}")
    assert res.returncode == 0, res.stderr[-2000:]
    out = res.stdout + res.stderr
    assert "config cache.dir" in out and "outside the run directory" in out


# -- file modes --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o027, 0o640), (0o002, 0o664)])
def test_netcdf_outputs_follow_the_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        write_netcdf(xr.Dataset({"x": ("t", np.arange(3.0))}), tmp_path / "a.nc")
    finally:
        os.umask(old)
    assert (tmp_path / "a.nc").stat().st_mode & 0o777 == mode
    assert [p.name for p in tmp_path.iterdir()] == ["a.nc"]


def test_write_replaces_a_planted_symlink_instead_of_writing_through_it(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (tmp_path / "out.nc").symlink_to(victim)
    write_netcdf(xr.Dataset({"x": ("t", np.arange(3.0))}), tmp_path / "out.nc")
    assert victim.read_text() == "precious" and not (tmp_path / "out.nc").is_symlink()


def test_station_named_na_stays_text(tmp_path):
    pd.DataFrame({"station": ["NA", "NULL", "S1"], "x": [1.0, np.nan, 2.0]}).to_csv(tmp_path / "t.csv", index=False)
    t = read_table(tmp_path / "t.csv")
    assert list(t["station"]) == ["NA", "NULL", "S1"] and np.isnan(t["x"][1])


# -- measured delays ---------------------------------------------------------------------------------------------


def plt_text(n=200, ztd=2100.0, doy0=1.0):
    doy = doy0 + (15 + 30 * np.arange(n)) / 1440
    return "".join(
        f"{d:.5f} 5.0 0.5 {ztd + np.sin(k / 9):.2f} 900.0 15.0 40.0 1.0 100.0 0.0\n" for k, d in enumerate(doy)
    )


def stations_csv(path: Path, *sites: str) -> Path:
    pd.DataFrame({"station": list(sites), "lat_deg": 32.0, "lon_deg": -111.0, "height_m": 900.0}).to_csv(
        path, index=False
    )
    return path


def test_ztd_files_that_are_truncated_empty_or_out_of_range(tmp_path):
    good = gzip.compress(plt_text().encode())
    (tmp_path / "ABCDdy_2015.plt.gz").write_bytes(good[: len(good) // 2])
    with pytest.raises(InputError, match="truncated or corrupt gzip file") as info:
        read_plt(tmp_path / "ABCDdy_2015.plt.gz")
    assert "ABCDdy_2015.plt.gz" in str(info.value) and info.value.station == "ABCD"
    (tmp_path / "EFGHdy_2015.plt").write_text("")
    with pytest.raises(InputError, match="holds no epochs"):
        read_plt(tmp_path / "EFGHdy_2015.plt")
    (tmp_path / "IJKLdy_2015.plt").write_text(plt_text(n=10, doy0=366.0))  # 2015 has 365 days
    with pytest.raises(InputError, match=r"day of year 366.* is outside \[1, 366\) for 2015"):
        read_plt(tmp_path / "IJKLdy_2015.plt")
    (tmp_path / "IJKLdy_2016.plt").write_text(plt_text(n=10, doy0=366.0))  # a leap year: fine
    t0 = read_plt(tmp_path / "IJKLdy_2016.plt")["time"].iloc[0]
    assert abs(t0 - pd.Timestamp("2016-12-31T00:15")) < pd.Timedelta("1s")


def test_implausible_ztd_is_rejected_per_epoch_and_counted(tmp_path):
    text = plt_text().splitlines()
    text[5] = text[5].replace(" 2100.", " 2100000.", 1)  # one epoch in micrometres
    (tmp_path / "ABCDdy_2015.plt").write_text("\n".join(text) + "\n")
    ds, rej = suominet_fleet([tmp_path / "ABCDdy_2015.plt"], stations_csv(tmp_path / "s.csv", "ABCD"))
    counts = dict(zip(rej["reason"], rej["count"]))
    assert counts["implausible"] == 1 and np.isfinite(ds["ztd"].values).sum() == 199
    (tmp_path / "ABCDdy_2015.plt").write_text(plt_text(ztd=2100.0 * 1e6))  # every epoch x 1e6
    with pytest.raises(InputError, match=r"every zenith delay is outside the plausible 1-3 m") as info:
        suominet_fleet([tmp_path / "ABCDdy_2015.plt"], tmp_path / "s.csv")
    assert info.value.station == "ABCD"


def test_sinex_site_codes_follow_the_grammar(tmp_path):
    sinex = "\n".join(
        [
            "%=TRO 2.00 COD 15:001:00000 COD 15:001:00000 15:002:00000 P MIX",
            "+TROP/DESCRIPTION",
            " SAMPLING TROP                 300",
            " SOLUTION_FIELDS_1             TROTOT STDEV",
            "-TROP/DESCRIPTION",
            "+TROP/STA_COORDINATES",
            " ../X  A    1 P -1000000.000 -5000000.000 3500000.000 IGS14 COD",
            "-TROP/STA_COORDINATES",
            "+TROP/SOLUTION",
            " ../X  15:001:00000 2400.0 1.0",
            "-TROP/SOLUTION",
            "%=ENDTRO",
            "",
        ]
    )
    (tmp_path / "a.TRO").write_text(sinex)
    with pytest.raises(InputError, match=r"a.TRO: line 10: station id '../X' is refused"):  # its first solution line
        read_sinex_tro(tmp_path / "a.TRO")


@pytest.mark.workflow
def test_truncated_ztd_file_stops_the_run_at_reading(world):
    good = gzip.compress(plt_text(n=48 * 40).encode())
    (world / "inputs" / "ABCDdy_2015.plt.gz").write_bytes(good[: len(good) // 2])
    stations_csv(world / "inputs" / "st.csv", "ABCD")
    hostile(
        world,
        config=f"ztd: {{files: ['{world / 'inputs'}/*.plt.gz'], "
        f"stations_csv: '{world / 'inputs' / 'st.csv'}', models: [mops]}}",
        want=["ABCDdy_2015.plt.gz", "truncated or corrupt gzip file"],
    )


# -- IMU recordings ------------------------------------------------------------------------------------------------


def test_recording_names_and_magnitudes(tmp_path):
    assert recording_name("/x/adis_16405_imu1.rda") == "adis_16405_imu1"
    with pytest.raises(InputError, match="recording id '<b>' is refused"):
        recording_name("/x/<b>.nc")
    rec = synthetic_recording("r", 1, 0.05, 125.0, default_truth()).rename({"signal": "imu"})
    rec["imu"].attrs = {}
    bad = rec.copy(deep=True)  # gyros in mdeg/h-like counts but labelled rad/s: 1e5 times too large
    bad["imu"] = bad["imu"] * xr.DataArray([1e5] * 3 + [1.0] * 3, dims="channel")
    bad.to_netcdf(tmp_path / "a.nc")
    with pytest.raises(InputError, match=r"recording a: channel gyro_x: \|sample\| .* exceeds imu.limits.max_gyro"):
        read_imu(tmp_path / "a.nc")
    dead = rec.copy(deep=True)
    v = dead["imu"].values.copy()
    v[:, 4] = 0.5
    dead["imu"] = (("time", "channel"), v)
    dead.to_netcdf(tmp_path / "b.nc")
    with pytest.raises(InputError, match="channel accel_y is constant"):
        read_imu(tmp_path / "b.nc")


@pytest.mark.workflow
def test_imu_recording_with_a_hostile_name_stops_before_any_job(world):
    rec = synthetic_recording("r", 1, 0.05, 125.0, default_truth()).rename({"signal": "imu"})
    rec["imu"].attrs = {}
    rec.to_netcdf(world / "inputs" / "a{b}.nc")
    hostile(world, "imu", config=f"imu: {{recordings: ['{world / 'inputs'}/*.nc']}}", want=["a{b}.nc", "braces"])
    assert not (world / "run" / "results").exists()


# -- one run per directory -----------------------------------------------------------------------------------------


@pytest.mark.workflow
def test_a_second_run_in_the_same_directory_is_told_plainly(world):
    run = world / "run"
    (run / ".snakemake").mkdir()
    with open(run / ".snakemake" / "tropobound.lock", "a+") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fh.write("pid 12345, started now: snakemake")
        fh.flush()
        text = hostile(
            world, want=["another Snakemake run is working in", "pid 12345", "do not use --rerun-incomplete"]
        )
    assert "rerun your command with the --rerun-incomplete" not in text
    assert not (run / "results").exists()


@pytest.mark.workflow
def test_every_third_sample_valid_stops_the_run_at_validation(world):
    ds, _ = generate_fleet(seed=3, n_stations=3, days=28, storm_station=None)
    x = ds["residual"].values.copy()
    x[1, np.arange(x.shape[1]) % 3 != 0] = np.nan
    ds["residual"] = (("station", "time"), x, {"units": "m"})
    path = world / "inputs" / "thirds.nc"
    ds.to_netcdf(path)
    hostile(
        world, "--config", f"residuals={path}", want=[str(path), "station S001", "no pair of valid samples at lag 1"]
    )


@pytest.mark.workflow
def test_sinex_site_code_that_names_a_path_stops_before_any_job(world):
    from test_readers import SINEX, sinex_rows

    text = SINEX.format(rows=sinex_rows(300)).replace(" WTZR ", " ../X ")
    (world / "inputs" / "day.TRO").write_text(text)
    hostile(
        world,
        config=f"ztd: {{files: ['{world / 'inputs'}/day.TRO'], models: [mops]}}",
        want=["day.TRO: line", "station id '../X' is refused"],
    )
    assert not (world / "run" / "results").exists()


@pytest.mark.workflow
def test_planted_cache_entries_in_a_real_run_are_recomputed_not_loaded(world, monkeypatch):
    """A run, then every cached part (arrays, and the outputs of reused jobs) replaced by a pickle that would
    write a file if loaded: the Kalman check is rerun from the cache directory, loads none of it, and gives the
    same record."""
    import pickle

    run = world / "run"
    res = snakemake(run, "results/verify/verify.json")  # the Kalman check and its cache; not the reports
    assert res.returncode == 0, all_text(run, res)[-3000:]
    record = json.loads((run / "results/verify/verify.json").read_text())
    pwned = world / "outside" / "pwned"
    monkeypatch.setenv("TB_PWNED", str(pwned))
    planted = 0
    for part in (run / "results/cache").glob("*/*/p*.*"):  # .npy arrays, .bin bytes
        part.write_bytes(pickle.dumps(Evil()))
        planted += 1
    assert planted > 0
    before = listing(world, run)
    res = snakemake(run, "results/verify/verify.json", "--forcerun", "verify_batch")  # the drives the cache holds
    text = all_text(run, res)
    assert res.returncode == 0, text[-3000:]
    assert not pwned.exists() and listing(world, run) == before
    assert "failed its check" in text
    again = json.loads((run / "results/verify/verify.json").read_text())
    assert again["worst_ratio"] == record["worst_ratio"] and again["holds"] == record["holds"]


@pytest.mark.workflow
def test_a_fifo_as_residuals_is_refused_before_it_is_opened(world):
    """Issue 30: a named pipe as `residuals` hung the DAG build with nothing printed."""
    fifo = world / "inputs" / "fleet.nc"
    os.mkfifo(fifo)
    hostile(
        world, config=f"residuals: '{fifo}'", want=["config residuals:", "is a FIFO (named pipe), not a regular file"]
    )


def test_special_files_are_refused_by_the_path_check(tmp_path):
    from tropobound.config import check_path
    from tropobound.errors import ConfigError

    os.mkfifo(tmp_path / "pipe")
    with pytest.raises(ConfigError, match="ztd.files: .*pipe' is a FIFO"):
        check_path(str(tmp_path / "pipe"), "ztd.files")
    with pytest.raises(ConfigError, match="character device"):
        check_path("/dev/null", "imu.recordings")
    assert check_path(str(tmp_path), "cache.dir") == str(tmp_path)  # a directory is no special file


@pytest.mark.parametrize(
    ("overrides", "key"),
    [
        ({"window": {"T2_s": float("inf")}}, "window.T2_s"),
        ({"window": {"T1_s": float("nan")}}, "window.T1_s"),
        ({"bound": {"tau_grid": {"max_s": float("inf")}}}, "bound.tau_grid.max_s"),
    ],
)
def test_an_infinite_window_or_grid_is_refused_naming_the_key(overrides, key):
    """Issue 30: `window.T2_s: .inf` ended in an OverflowError."""
    import tropobound
    from tropobound.errors import ConfigError

    with pytest.raises(ConfigError, match=rf"config {key}: .* is not a finite number of seconds"):
        tropobound.settings(overrides)


def test_a_station_of_95_percent_gaps_is_refused_by_name_at_validation():
    """Issue 30: a year at 30 min with 95 % gaps passed validation (876 valid samples, above the 720 minimum)
    and then failed in the bias bounds naming no station, or was silently left out of the fleet's bias."""
    import tropobound

    ds, _ = generate_fleet(seed=4, n_stations=4, sample_interval_s=1800.0, storm_station=None)
    x = ds["residual"].values
    rng = np.random.default_rng(0)
    x[1, rng.random(x.shape[1]) < 0.95] = np.nan
    with pytest.raises(
        InputError, match=r"station S001: no window of T1 \(36 samples of 1800 s\) has half its samples"
    ):
        tropobound.fit_bound(ds)
    from tropobound.io.residuals import check_bias_windows

    valid = np.zeros((1, 100), bool)
    valid[0, 10:15] = True  # 5 valid in a row: a window of 10 is half valid there
    check_bias_windows(valid, 10, 60.0, ["A"], "f")
    with pytest.raises(InputError, match="station B: no window of T1"):
        check_bias_windows(valid, 12, 60.0, ["B"], "f")


@pytest.mark.workflow
def test_a_planted_link_to_outside_stops_the_run_before_any_write(world):
    """Issue 30: a symlink planted at results/benchmarks/validate_residuals.tsv was written through."""
    run = world / "run"
    (run / "results" / "benchmarks").mkdir(parents=True)
    os.symlink(world / "outside" / "victim.nc", run / "results" / "benchmarks" / "validate_residuals.tsv")
    res = snakemake(run)
    text = all_text(run, res)
    assert res.returncode != 0 and "results/benchmarks/validate_residuals.tsv -> " in text, text[-2000:]
    assert "point outside it" in text
    assert (world / "outside" / "victim.nc").read_text() == "precious"


@pytest.mark.workflow
def test_a_killed_runs_stale_lock_does_not_stop_the_resume(world):
    """Issue 30: after kill -9 the README's --rerun-incomplete was refused until --unlock."""
    run = world / "run"
    assert snakemake(run, "-n").returncode == 0
    locks = run / ".snakemake" / "locks"
    locks.mkdir(parents=True, exist_ok=True)
    (locks / "0.output.lock").write_text(str(run / "results" / "guarantee.json") + "\n")  # what a killed run leaves
    (locks / "0.input.lock").write_text(str(run / "resources" / "default_fleet.nc") + "\n")
    res = snakemake(run, "--rerun-incomplete", "--until", "validate_residuals")
    text = all_text(run, res)
    assert res.returncode == 0, text[-3000:]
    assert "removed the stale Snakemake lock" in text and not list(locks.glob("*.lock"))


def test_a_plt_linked_to_a_system_file_is_refused_without_quoting_it(tmp_path):
    """Issue 30: a .plt symlinked to a system file quoted its first line in the error."""
    secret = tmp_path / "secret.txt"
    secret.write_text("sys-account:x:hunter2 secret text\n")
    link = tmp_path / "ABCDdy_2015.plt"
    os.symlink(secret, link)
    with pytest.raises(
        InputError, match=r"ABCDdy_2015.plt: station ABCD: cannot be read as a SuomiNet .plt table"
    ) as info:
        read_plt(link)
    assert "hunter2" not in str(info.value) and "secret text" not in str(info.value)


def test_a_360_day_calendar_is_named_not_asked_for(tmp_path):
    """Issue 30: the 360-day calendar's error asked for the CF units the file already has."""
    from tropobound.io.residuals import open_residuals

    ds, _ = generate_fleet(seed=3, n_stations=2, days=14, storm_station=None)
    ds = ds.assign_coords(time=np.arange(ds.sizes["time"]) * 300.0)
    ds["time"].attrs.update(units="seconds since 2018-01-01", calendar="360_day")
    ds.to_netcdf(tmp_path / "f.nc")
    with pytest.raises(InputError, match=r"units 'seconds since 2018-01-01' in the '360_day' calendar"):
        open_residuals(tmp_path / "f.nc")


class _Job:
    """The parts of a Snakemake ``script:`` object that :func:`tropobound.cache.reuse_outputs` reads."""

    def __init__(self, d, params):
        self.rule, self.input, self.log = "demo", [str(d / "in.nc"), str(d / "in.txt")], [str(d / "demo.log")]
        self.output = [str(d / "out.txt"), str(d / "pages")]
        self.params, self.wildcards = params, {}


def test_a_job_is_reused_only_when_its_inputs_settings_and_code_are_unchanged(tmp_path):
    """Outputs come back byte for byte without running the job; new bytes, settings or a netCDF's values rerun it,
    a netCDF written again with only its history changed does not; a forged entry is refused."""
    xr.Dataset({"x": ("t", np.arange(4.0))}, attrs={"history": "1"}).to_netcdf(tmp_path / "in.nc")
    (tmp_path / "in.txt").write_text("a")
    calls = []

    def run():
        calls.append(1)
        (tmp_path / "out.txt").write_text(f"{(tmp_path / 'in.txt').read_text()} {len(calls)}")
        (tmp_path / "pages").mkdir(exist_ok=True)
        (tmp_path / "pages" / "p.png").write_bytes(b"\x89PNG" + bytes(len(calls)))

    def job(params=None):
        (tmp_path / "out.txt").unlink(missing_ok=True)  # Snakemake removes a job's outputs before it starts
        shutil.rmtree(tmp_path / "pages", ignore_errors=True)
        return cache.reuse_outputs(_Job(tmp_path, params or {"k": 1}), run, tmp_path / "cache")

    assert job() is False and len(calls) == 1
    first = (tmp_path / "out.txt").read_text(), (tmp_path / "pages" / "p.png").read_bytes()
    assert job() is True and len(calls) == 1
    assert ((tmp_path / "out.txt").read_text(), (tmp_path / "pages" / "p.png").read_bytes()) == first
    assert "reused" in (tmp_path / "demo.log").read_text()
    xr.Dataset({"x": ("t", np.arange(4.0))}, attrs={"history": "2"}).to_netcdf(tmp_path / "in.nc")
    assert job() is True  # the same values, written again
    xr.Dataset({"x": ("t", np.arange(4.0) + 1)}, attrs={"history": "2"}).to_netcdf(tmp_path / "in.nc")
    assert job() is False and len(calls) == 2
    assert job({"k": 2}) is False and len(calls) == 3
    (tmp_path / "in.txt").write_text("b")
    assert job({"k": 2}) is False and (tmp_path / "out.txt").read_text() == "b 4"
    for meta in (tmp_path / "cache").glob("*/*/entry.json"):  # forge every entry: each is refused, the job runs
        m = json.loads(meta.read_text())
        m["parts"] = {k: "0" * 64 for k in m["parts"]}
        meta.write_text(json.dumps(m))
    assert job({"k": 2}) is False and len(calls) == 5 and (tmp_path / "out.txt").read_text() == "b 5"
