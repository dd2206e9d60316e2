"""The stages the rules call, without Snakemake: spectra of batches, their merge, the fit, the check, the reports."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
import xarray as xr
from pypdf import PdfReader

from tropobound.config_types import section
from tropobound.io.residuals import validate_residuals
from tropobound.noise.models import model_from_components
from tropobound.report.assemble import build_reports
from tropobound.report.load import RunOutputs
from tropobound.segmentation.segment import SegmentParams
from tropobound.stages.fit import BOUND_MODELS, fleet_envelope, fleet_model, fleet_model_record, frontier_table
from tropobound.stages.guarantee import verdict
from tropobound.stages.spectra import SpectralParams, batch_envelope, batch_spectra, segments_table
from tropobound.stages.verify import compare_models, verify_fleet
from tropobound.synthetic.fleet import generate_fleet

T1, T2, DT = 6 * 3600.0, 12 * 3600.0, 300.0
BOUND = section("bound", {"tau_grid": {"min_s": 600, "max_s": 1e6, "n": 60}, "tau_criterion": "min_sigma"})


@pytest.fixture(scope="module")
def small():
    ds, _ = generate_fleet(seed=7, n_stations=4, days=21, storm_station=None)
    ds = validate_residuals(ds, "small", min_valid=10)
    params = SpectralParams(T1, T2, segmentation=SegmentParams())
    parts = [batch_spectra(ds.isel(station=sl), params) for sl in (slice(0, 2), slice(2, 4))]
    return ds, params, parts


def test_segments_from_the_cache_are_the_segments_computed(small, tmp_path, monkeypatch):
    """A station's segments (bounds, classes, reasons and every statistic) come back from the cache unchanged,
    and without the change-point search; a changed sample is searched again."""
    from tropobound.stages import spectra

    ds, params, _ = small
    direct = spectra.segment_fleet(ds, params)
    stored = spectra.segment_fleet(ds, params, cache_dir=tmp_path)

    def searched(*args, **kwargs):
        raise RuntimeError("searched again")

    monkeypatch.setattr(spectra, "segment_station", searched)
    again = spectra.segment_fleet(ds, params, cache_dir=tmp_path)
    for result in (stored, again):
        assert result == direct  # start, stop, category, reason
        assert [[s.stats for s in v] for v in result.values()] == [[s.stats for s in v] for v in direct.values()]
    changed = ds.copy(deep=True)
    changed["residual"][0, 100] += 0.01
    with pytest.raises(ValueError, match="searched again"):
        spectra.segment_fleet(changed, params, cache_dir=tmp_path)


def test_segment_spectra_from_the_cache_equal_a_full_estimate_and_a_grown_record_recomputes_its_end(
    small, tmp_path, monkeypatch
):
    """Segment PSDs with the cache equal those without (to 1e-6 of the largest value: the prewhitened estimator's
    single-precision FFTs are as long as a chunk's longest need, so a segment's digits beyond the seventh depend on
    the segments estimated with it; counts and coefficients exactly); a second pass
    estimates nothing; a record that grew by a week estimates only the segments whose samples changed (its open
    last one and what follows), and still equals a full estimate of the grown record."""
    from tropobound.stages import spectra

    _, params, _ = small
    month, _ = generate_fleet(seed=7, n_stations=4, days=28, storm_station=None)
    grown = validate_residuals(month, "grown", min_valid=10)
    ds = validate_residuals(month.isel(time=slice(0, 21 * 288)), "three weeks", min_valid=10)
    mid, n, m = 14 * 288, ds.sizes["time"], grown.sizes["time"]  # two segments a station: a closed one, an open one
    segs = {
        k: [dataclasses.replace(v[0], stop=mid), dataclasses.replace(v[0], start=mid, stop=n)]
        for k, v in spectra.segment_fleet(ds, params).items()
    }
    _, direct = spectra.fleet_segment_psds(ds, params, segments=segs)
    rows = []
    real = spectra._psd_chunk
    monkeypatch.setattr(spectra, "_psd_chunk", lambda X, dt, params: rows.append(len(X)) or real(X, dt, params))
    _, stored = spectra.fleet_segment_psds(ds, params, segments=segs, cache_dir=tmp_path)
    assert sum(rows) == direct.psd.shape[0] > 0
    rows.clear()
    _, again = spectra.fleet_segment_psds(ds, params, segments=segs, cache_dir=tmp_path)
    assert rows == []  # every segment from the cache
    for got in (stored, again):
        np.testing.assert_array_equal(got.frequency, direct.frequency)
        _same_spectra(got, direct)
    one = spectra._psd_row(
        spectra.mask_faults(ds["residual"].values[0], segs["S000"])[: segs["S000"][0].stop],
        DT,
        (params.T1, params.T2, params.estimator, params.pad_factor),
    )
    np.testing.assert_allclose(one[0], direct.psd[0], rtol=1e-6, atol=1e-6 * np.abs(direct.psd).max())  # its key
    gsegs = {k: [v[0], dataclasses.replace(v[1], stop=m)] for k, v in segs.items()}  # the open one grew
    _, full = spectra.fleet_segment_psds(grown, params, segments=gsegs)
    rows.clear()
    _, updated = spectra.fleet_segment_psds(grown, params, segments=gsegs, cache_dir=tmp_path)
    assert sum(rows) == 4 == full.psd.shape[0] // 2  # the open segments only
    _same_spectra(updated, full)


def _same_spectra(got, want) -> None:
    for k in ("n_pairs", "n_valid", "prewhiten_phi"):
        np.testing.assert_array_equal(getattr(got, k), getattr(want, k), err_msg=k)
    for k in ("psd", "acf"):
        w = getattr(want, k)
        np.testing.assert_allclose(getattr(got, k), w, rtol=1e-6, atol=1e-6 * np.abs(w).max(), err_msg=k)


def test_merged_batch_envelopes_equal_the_envelope_of_the_whole_fleet(small):
    ds, params, parts = small
    merged = fleet_envelope([batch_envelope(p) for p in parts])
    whole = batch_envelope(batch_spectra(ds, params))
    # not bit-equal: segments are stacked NaN-padded to the batch's longest, so the FFT lengths and their
    # rounding follow the batch (1e-7 of a value where the PSD is 1e-4 of its peak)
    peak = float(np.max(np.abs(whole["envelope"].values)))
    np.testing.assert_allclose(merged["envelope"].values, whole["envelope"].values, rtol=1e-6, atol=1e-9 * peak)
    # the envelope is the largest segment PSD at every frequency (Eq. 19), and one of them
    psd = np.concatenate([s["psd"].values[s["in_envelope"].values.astype(bool)] for p in parts for s in p])
    np.testing.assert_array_equal(merged["envelope"].values, psd.max(axis=0))


@pytest.mark.parametrize("kind", BOUND_MODELS)
def test_fit_lies_on_or_above_the_envelope_and_records_itself(small, kind):
    ds, _, parts = small
    env = fleet_envelope([batch_envelope(p) for p in parts])
    fit, out, candidates = fleet_model(env, DT, BOUND.model_copy(update={"model": kind}))
    assert fit.kind == kind and set(candidates) == set(BOUND_MODELS)
    assert np.all(out["bound"].values >= out["envelope"].values)
    assert np.nanmin(out["margin"].values) == pytest.approx(fit.min_margin_db, abs=1e-12)
    assert fit.min_margin_db >= 0 and fit.min_margin_db < 1e-6  # tight: the smallest sigma on the grid
    table = frontier_table(fit)
    assert int(table["chosen"].sum()) == 1 and table["tau_s"].is_monotonic_increasing
    segs = pd.concat([segments_table(p) for p in parts], ignore_index=True)
    settings = section("", {"window": {"T1_s": T1, "T2_s": T2}, "psd": {"estimator": "prewhitened"}, "bound": BOUND})
    path = ds.attrs["source"]
    rec = fleet_model_record(fit, out, DT, 4, int(segs["in_envelope"].sum()), __file__, settings, candidates)
    assert rec["sigma_m"] == fit.sigma and rec["phi"] == pytest.approx(np.exp(-DT / fit.tau))
    assert rec["driving_station"] in set(ds["station"].values) and path == "small"
    # the record's components are the model: its PSD read back is the bound written to the envelope
    back = model_from_components(rec["components"])
    np.testing.assert_array_equal(back.sampled_psd(out["frequency"].values, DT), out["bound"].values)
    assert rec["model"] == kind and rec["white_var_m2"] == fit.white_level / DT
    assert [c["kind"] for c in rec["components"]] == (["fogm"] if kind == "fogm" else ["white", "fogm"])
    assert set(rec["candidates"]) == set(BOUND_MODELS)
    # FOGM + white is at least as tight as the FOGM where the envelope is large, and both bound it
    for c in candidates.values():
        assert np.all(c.model.sampled_psd(out["frequency"].values, DT) >= out["envelope"].values)


def test_fit_read_back_from_the_cache_is_the_fit(small, tmp_path, monkeypatch):
    """The fit's linear programs are cached on the envelope: a second fit solves none and gives the same bound."""
    import tropobound.stages.fit as stage

    _, _, parts = small
    env = fleet_envelope([batch_envelope(p) for p in parts])
    fresh = fleet_model(env, DT, BOUND.model_copy(update={"model": "fogm_white"}))[0]
    first = fleet_model(env, DT, BOUND.model_copy(update={"model": "fogm_white"}), cache_dir=str(tmp_path / "cache"))[0]

    def no_solve(*args, **kwargs):
        raise AssertionError("the linear programs were solved again")

    monkeypatch.setattr(stage, "fit_composite", no_solve)
    again = fleet_model(env, DT, BOUND.model_copy(update={"model": "fogm_white"}), cache_dir=str(tmp_path / "cache"))[0]
    for fit in (first, again):
        assert (fit.sigma, fit.tau, fit.white_level, fit.min_margin_db) == (
            fresh.sigma,
            fresh.tau,
            fresh.white_level,
            fresh.min_margin_db,
        )
        pd.testing.assert_frame_equal(fit.frontier, fresh.frontier)
    with pytest.raises(AssertionError, match="solved again"):  # a changed envelope is solved again
        changed = env.copy()
        changed["envelope"] = 1.5 * env["envelope"]
        fleet_model(changed, DT, BOUND.model_copy(update={"model": "fogm_white"}), cache_dir=str(tmp_path / "cache"))


@pytest.mark.parametrize("kind", BOUND_MODELS)
def test_verify_and_the_report_assembled_from_the_stages(small, tmp_path, kind):
    ds, _, parts = small
    spectra = [s for p in parts for s in p]
    env = fleet_envelope([batch_envelope(p) for p in parts])
    fit, out, candidates = fleet_model(env, DT, BOUND.model_copy(update={"model": kind}))
    segs = pd.concat([segments_table(p) for p in parts], ignore_index=True)
    summary, record = verify_fleet(ds, segs, out, fit.model, DT, filters=("gnss",))
    assert record["holds"] and record["n_segments_checked"] == int(segs["in_envelope"].sum())
    comparison = compare_models({k: c.model for k, c in candidates.items()}, out, DT)
    assert set(comparison["model"]) == set(BOUND_MODELS) and (comparison["ratio"] <= 1 + 1e-9).all()
    settings = section("", {"window": {"T1_s": T1, "T2_s": T2}, "psd": {"estimator": "prewhitened"}, "bound": BOUND})
    model = verdict(fleet_model_record(fit, out, DT, 4, len(segs), __file__, settings, candidates), record)
    run = RunOutputs(
        name="",
        model=model,
        envelope=out,
        frontier=frontier_table(fit),
        segments=segs,
        residuals=ds,
        psd={str(s["station"].values): s for s in spectra},
        verify=record,
        verify_summary=summary,
        comparison=comparison,
    )
    built = build_reports([run], tmp_path, per_page=2, processes=2)
    pdf = PdfReader(built["pdf"])
    html = built["html"].read_text()
    assert len(pdf.pages) >= 6
    assert "HELD" in html and "bounds (Kalman check)" in html and "each candidate bound" in html
    assert ("FOGM + white bound" in html) == (kind == "fogm_white")
    assert all(f"S00{k}" in html for k in range(4))
    assert isinstance(out, xr.Dataset)


def test_a_jobs_log_says_its_start_up_and_its_work(tmp_path):
    """tropobound.stages.runlog: the job's log opens with the seconds its process ran before the work (the
    interpreter, the preamble, the imports) and, on success, ends with the work's seconds; a refusal ends the job
    with status 1 and its message, and no work line."""
    import re

    from tropobound.errors import InputError
    from tropobound.stages.runlog import logged

    path = tmp_path / "job.log"
    with logged(str(path)) as log:
        log.info("working")
    text = path.read_text()
    up = re.search(r"job start-up \(interpreter, preamble, imports\): ([\d.]+) s", text)
    work = re.search(r"job work: ([\d.]+) s", text)
    assert up and work and float(up[1]) > 0 and text.index("working") < work.start()
    with pytest.raises(SystemExit) as stop, logged(str(path)):
        raise InputError("x.nc", "refused")
    assert stop.value.code == 1 and "refused" in path.read_text() and "job work" not in path.read_text()
