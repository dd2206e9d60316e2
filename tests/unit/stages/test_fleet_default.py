"""The embedded default fleet end to end in the package (no Snakemake): segmentation, faults, bound vs truth."""

import numpy as np
import pytest

from tropobound.config_types import section
from tropobound.io.residuals import validate_residuals
from tropobound.noise.models import FOGM
from tropobound.segmentation.segment import SegmentParams
from tropobound.spectral.psd import max_lag_samples, psd_from_acf
from tropobound.stages.fit import fleet_model
from tropobound.stages.spectra import SpectralParams, batch_envelope, batch_spectra, segments_table
from tropobound.synthetic.fleet import generate_fleet

#: the default fleet, generated and fitted once for the module (about 50 s of set-up)
pytestmark = pytest.mark.slow

T1, T2, DT = 18 * 3600.0, 36 * 3600.0, 300.0


@pytest.fixture(scope="module")
def fleet():
    ds, truth = generate_fleet()  # the default: seed 2018, 100 stations, 2018 at 5 min
    ds = validate_residuals(ds, "default", min_valid=4320)
    params = SpectralParams(T1, T2, segmentation=SegmentParams())
    spectra = batch_spectra(ds, params, threads=2)
    env = batch_envelope(spectra)
    bound = section("bound", {"tau_grid": {"min_s": 600, "max_s": 1e6, "n": 200}, "tau_criterion": "min_sigma"})
    fit, out, _ = fleet_model(env, DT, bound)
    return ds, truth, segments_table(spectra), fit, out


def test_seasonal_stations_are_split(fleet):
    _, truth, table, _, _ = fleet
    for t in truth:
        n = int(((table["station"] == t.station) & table["in_envelope"]).sum())
        if t.seasonal_amplitude > 0:
            assert n >= 2, t.station


def test_storm_step_is_the_only_fault(fleet):
    ds, truth, table, _, _ = fleet
    faults = table[table["category"] == "fault"]
    storm = [t for t in truth if t.storm]
    assert len(storm) == 1 and list(faults["station"]) == [storm[0].station]
    f = faults.iloc[0]
    t0, t1 = np.datetime64(storm[0].storm["start"]), np.datetime64(storm[0].storm["end"])
    a, b = np.datetime64(f["start"]), np.datetime64(f["end"])
    overlap = (min(b, t1) - max(a, t0)) / (t1 - t0)
    assert overlap > 0.9 and (b - a) / (t1 - t0) < 1.1
    assert f["step_m"] == pytest.approx(storm[0].storm["step_m"], abs=0.03)
    assert not f["in_envelope"]
    # the rest of the station still contributes, without the fault's epochs
    rest = table[(table["station"] == storm[0].station) & table["in_envelope"]]
    assert len(rest) >= 1
    fault_epochs = int(round((t1 - t0) / np.timedelta64(300, "s"))) + 1
    assert rest["n_valid"].sum() <= ds.sizes["time"] - fault_epochs


def test_bound_covers_every_station_true_psd(fleet):
    """The FOGM bound lies above the transform of each station's true windowed ACF at its noisiest."""
    _, truth, _, fit, out = fleet
    f = out["frequency"].values
    K = max_lag_samples(T2, DT)
    bound = fit.model.sampled_psd(f, DT)
    for t in truth:
        R = FOGM(t.sigma_max_m, t.tau_s).acf(np.arange(K + 1) * DT)
        R[0] += t.white_sigma_m**2
        true = psd_from_acf(R, DT, T1, T2, 4)
        assert np.all(bound >= true), (t.station, float(np.min(bound / np.where(true > 0, true, np.inf))))
    assert np.all(out["bound"].values >= out["envelope"].values)


def test_categories_recorded(fleet):
    _, _, table, _, _ = fleet
    assert set(table["category"]) <= {"wss", "slow", "unstable", "fault"}
    assert (table["category"] == "unstable").sum() == 0  # no 1/f noise in this fleet
    assert table["reason"].str.len().min() > 10


def test_the_readmes_default_model_line_is_what_the_default_fit_gives():
    """The README's set-up section quotes the default run's summary line; the library's fit of the same data
    (the workflow's, by test_workflow's library-equals-workflow test) must give exactly that line's figures."""
    import re

    import tropobound
    from conftest import ROOT

    readme = (ROOT / "README.md").read_text()
    m = re.search(
        r"fleet_model\.json: fogm sigma ([\d.]+) cm, tau ([\d.]+) h; coverage requested 95.0 %, "
        r"reached ([\d.]+) % of new stations' true PSDs with 95.0 % confidence \(rank; (\d+) station units",
        readme,
    )
    assert m, "the README's set-up section has no default model line"
    ds, _ = generate_fleet()
    b = tropobound.fit_bound(ds, threads=2)
    got = (
        f"{100 * b.fit.sigma:.2f}",
        f"{b.fit.tau / 3600:.2f}",
        f"{100 * b.coverage['coverage_reached']:.1f}",
        str(b.coverage["n_units"]),
    )
    assert got == m.groups()
