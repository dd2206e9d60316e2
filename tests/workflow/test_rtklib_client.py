"""RTKLIB as a real client: Debian's rnx2rtkp runs the exported model on RTKLIB's own test data, and its solution
status output comes back through the workflow as measured delays and residuals (no mocks)."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest
import xarray as xr
from test_workflow import snakemake, user_run  # noqa: F401  (the session's shared user run)

from conftest import dataset_file, requires_dataset
from tropobound.io.rtklib import read_rtklib_stat
from tropobound.io.sinex import ecef_to_geodetic
from tropobound.stages.export import RTKLIB_MERGE
from tropobound.troposphere import GPT2w, mops_zenith

#: A user's own PPP options (RTKLIB 2.4.3 keys), the zenith delay *not* estimated: the fragment must switch it on.
USER_PPP = """\
pos1-posmode       =ppp-static
pos1-frequency     =l1+2
pos1-soltype       =forward
pos1-elmask        =10
pos1-ionoopt       =dual-freq
pos1-tropopt       =saas
pos1-sateph        =brdc
out-outstat        =state
"""
#: RTKLIB's own default process noise of the zenith delay, m/sqrt(s) (rtklib.h, prcopt_default: prn[2]).
RTKLIB_DEFAULT_PRNTROP = 1e-4


def _rnx2rtkp(folder, conf_text: str, site: str = "0759") -> tuple[subprocess.CompletedProcess, list[float]]:
    """Run the documented merge and rnx2rtkp in ``folder`` on a station of the test data; return it and the sds."""
    folder.mkdir()
    for ext in ("o", "n"):
        shutil.copyfile(dataset_file("rtklib-test", f"{site}0920.05{ext}"), folder / f"{site}0920.05{ext}")
    (folder / "your.conf").write_text(USER_PPP)
    (folder / "rtklib.conf").write_text(conf_text)
    command = RTKLIB_MERGE.replace("SITE", site).replace("OBS", f"{site}0920.05o").replace("NAV", f"{site}0920.05n")
    res = subprocess.run(["bash", "-c", command], cwd=folder, capture_output=True, text=True)
    stat = folder / f"{site}.pos.stat"
    sd = [float(ln.split(",")[6]) for ln in stat.read_text().splitlines() if ln.startswith("$TROP")]
    return res, sd


@requires_dataset("rtklib-test")
@requires_dataset("gpt-grids")
@pytest.mark.workflow
@pytest.mark.skipif(shutil.which("rnx2rtkp") is None, reason="needs rnx2rtkp: apt-get install rtklib")
def test_rtklib_runs_the_exported_model_and_its_delays_come_back_as_residuals(user_run, tmp_path):  # noqa: F811
    """The exported rtklib.conf, merged after a user's PPP options by the documented command, runs in rnx2rtkp:

    - the run succeeds with every epoch a PPP solution and no option refused;
    - RTKLIB used the exported process noise: the zenith delay's sd differs from the run with RTKLIB's default in
      the direction the values differ (a larger K lets the delay's variance grow more each epoch), and the same
      fragment without its stats-prntrop line gives the default run's output byte for byte;
    - its solution status file, read by the workflow (``ztd.files``), gives measured delays equal to RTKLIB's and
      MOPS residuals equal to RTKLIB's delay less MOPS at the station's position from RTKLIB's own $POS.
    """
    fragment = (user_run / "results/model/exports/rtklib.conf").read_text()
    k = json.loads((user_run / "results/model/exports/troposphere.json").read_text())["forms"]["random_walk"]
    k = k["K_m_per_sqrt_s"]
    assert f"stats-prntrop      ={k:.6e}" in fragment and "pos1-tropopt       =est-ztd" in fragment
    exported, sd = _rnx2rtkp(tmp_path / "exported", fragment)
    without = "".join(ln for ln in fragment.splitlines(keepends=True) if not ln.startswith("stats-prntrop"))
    default, sd0 = _rnx2rtkp(tmp_path / "default", without)
    for res in (exported, default):
        assert res.returncode == 0, res.stderr
        assert "invalid option" not in res.stderr and "error" not in res.stderr.lower(), res.stderr
    assert len(sd) == len(sd0) == 120  # an hour at 30 s, every epoch estimated
    pos = (tmp_path / "exported/0759.pos").read_text().splitlines()
    assert all(ln.split()[5] == "6" for ln in pos if ln[:1].isdigit())  # Q = 6: PPP
    assert np.sign(sd[-1] - sd0[-1]) == np.sign(k - RTKLIB_DEFAULT_PRNTROP) != 0
    control = (tmp_path / "control").mkdir() or tmp_path / "control"
    (control / "your.conf").write_text(USER_PPP + "pos1-tropopt       =est-ztd\n")
    for ext in ("o", "n"):
        shutil.copyfile(dataset_file("rtklib-test", f"07590920.05{ext}"), control / f"07590920.05{ext}")
    subprocess.run(
        ["rnx2rtkp", "-k", "your.conf", "-o", "0759.pos", "07590920.05o", "07590920.05n"],
        cwd=control,
        capture_output=True,
        check=True,
    )
    assert (control / "0759.pos.stat").read_bytes() == (tmp_path / "default/0759.pos.stat").read_bytes()

    stat = tmp_path / "exported/0759.pos.stat"
    run = tmp_path / "run"
    run.mkdir()
    grid = dataset_file("gpt-grids", "gpt2_5w.grd")  # MOPS's geoid: sea-level heights from RTKLIB's ellipsoidal ones
    (run / "rtklib.yaml").write_text(f'ztd:\n  files: ["{stat}"]\n  models: [mops]\n  gpt2w_grid: "{grid}"\n')
    snakemake(run, "residuals", "--configfile", str(run / "rtklib.yaml"))
    rows, _ = read_rtklib_stat(stat)
    measured = xr.load_dataset(next((run / "results/ztd/batches").glob("*.nc")))["ztd"].sel(station="0759")
    measured = measured.dropna("time")
    on_grid = rows["time"].dt.round("30s").to_numpy()  # RTKLIB writes some epochs 1 ms early (519659.999)
    assert np.abs(rows["time"].to_numpy() - on_grid).max() <= np.timedelta64(1, "ms")
    assert np.array_equal(measured["time"].values, on_grid)
    assert measured.attrs["units"] == "mm" and np.allclose(measured.values, rows["ztd_mm"].to_numpy(), atol=1e-9)
    res = xr.load_dataset(next((run / "results/residuals/mops").glob("*.nc")))["residual"].sel(station="0759")
    res = res.dropna("time")
    xyz = [[float(v) for v in ln.split(",")[4:7]] for ln in stat.read_text().splitlines() if ln.startswith("$POS")]
    lat, lon, h = ecef_to_geodetic(*np.mean(xyz, axis=0))
    t = res["time"].values
    mjd = (t - np.datetime64("1858-11-17T00:00:00", "ns")) / np.timedelta64(86400, "s")
    doy = 1.0 + (t - t.astype("datetime64[Y]").astype("datetime64[ns]")) / np.timedelta64(86400, "s")
    undulation = float(GPT2w(grid)(mjd[:1], lat, lon, h).undu[0])
    zhd, zwd = mops_zenith(lat, h - undulation, doy)
    assert np.allclose(res.values, rows["ztd_mm"].to_numpy() / 1e3 - (zhd + zwd), atol=1e-6)
