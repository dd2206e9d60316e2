"""The report module on its own: no backend switch at import, figures from plain data."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import xarray as xr


def test_import_leaves_the_users_matplotlib_backend_alone():
    code = "import matplotlib; matplotlib.use('svg'); import tropobound.report; print(matplotlib.get_backend())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "svg"


def test_window_figure_renders_png_and_a_vector_pdf():
    from tropobound.report.figures import fig_window
    from tropobound.report.render import render

    png, pdf = render(fig_window(64800.0, 129600.0))
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and pdf[:5] == b"%PDF-"


def test_pages_for_the_closest_stations_and_every_flagged_one():
    import pandas as pd

    from tropobound.report.assemble import stations_to_draw

    margins = pd.DataFrame({"station": [f"S{i:03d}" for i in range(10)], "min_margin_db": range(10)})
    segs = pd.DataFrame({"station": ["S007", "S009", "S001"], "category": ["fault", "unstable", "wss"]})
    assert stations_to_draw(margins, segs, 3) == ["S000", "S001", "S002", "S007", "S009"]
    assert stations_to_draw(margins, segs, 0) == ["S007", "S009"]
    assert stations_to_draw(margins, segs, None) == list(margins["station"])


def test_psd_bundles_read_one_station_at_a_time(tmp_path):
    from tropobound.io.products import PSDBundles, bundle_stations, read_station_psd, write_psd_bundle
    from tropobound.io.residuals import validate_residuals
    from tropobound.stages.spectra import SpectralParams, batch_spectra
    from tropobound.synthetic.fleet import generate_fleet

    ds, _ = generate_fleet(seed=4, n_stations=3, days=10, storm_station=None)
    spectra = batch_spectra(validate_residuals(ds, "t", min_valid=10), SpectralParams(3 * 3600.0, 6 * 3600.0))
    write_psd_bundle(spectra[:2], tmp_path / "00000.nc", batch="00000")
    write_psd_bundle(spectra[2:], tmp_path / "00001.nc", batch="00001")
    assert bundle_stations(tmp_path / "00000.nc") == ["S000", "S001"]
    lazy = PSDBundles([tmp_path / "00000.nc", tmp_path / "00001.nc"])
    assert list(lazy) == ["S000", "S001", "S002"] and len(lazy) == 3
    for s, want in zip(lazy, spectra):
        xr.testing.assert_identical(lazy[s], want)
    xr.testing.assert_identical(read_station_psd(tmp_path / "00001.nc", "S002"), spectra[2])
    picked = lazy.subset(["S002", "S000"])
    assert list(picked) == ["S002", "S000"]
    xr.testing.assert_identical(picked["S000"], spectra[0])
    assert [s for s, _ in lazy.items()] == ["S000", "S001", "S002"]
    flat = xr.open_dataset(tmp_path / "00000.nc")  # CF indexed ragged array (CF-1.8 9.3.4)
    assert flat["station_index"].attrs["instance_dimension"] == "station"
    assert flat.sizes["segment"] == sum(d.sizes["segment"] for d in spectra[:2])
    with pytest.raises(KeyError):
        lazy["S999"]


def test_summaries_read_one_batch_at_a_time_and_figure4_samples(tmp_path):
    """read_summaries: the margins of the stations' PSDs, and at most max_curves of Figure 4's curves."""
    from tropobound.io.files import write_netcdf
    from tropobound.io.residuals import validate_residuals
    from tropobound.stages.spectra import SpectralParams, batch_spectra
    from tropobound.stages.summaries import batch_summary, read_summaries, segment_curves, station_margins_of
    from tropobound.synthetic.fleet import generate_fleet

    ds, _ = generate_fleet(seed=5, n_stations=6, days=20, storm_station=2)
    spectra = batch_spectra(validate_residuals(ds, "t", min_valid=10), SpectralParams(3 * 3600.0, 6 * 3600.0))
    files = []
    for k, part in enumerate((spectra[:2], spectra[2:5], spectra[5:])):
        files.append(tmp_path / f"{k:05d}.summary.nc")
        write_netcdf(batch_summary(part), files[-1])
    f = spectra[0]["frequency"].values
    bound = 1e3 * np.nanmax([np.nanmax(s["psd"].values) for s in spectra]) * np.ones(f.size)
    margins, curves = read_summaries(files, bound)
    want = station_margins_of(spectra, f, bound)
    pd.testing.assert_frame_equal(margins, want)
    every_curve = segment_curves(spectra, f)
    n = every_curve.sizes["member"]
    assert curves.attrs == {"n_members": n, "every": 1}
    np.testing.assert_array_equal(curves["psd"].values, every_curve["psd"].values)
    _, few = read_summaries(files, bound, max_curves=3)
    every = -(-n // 3)
    assert few.attrs == {"n_members": n, "every": every} and few.sizes["member"] <= 3
    np.testing.assert_array_equal(few["psd"].values, every_curve["psd"].values[::every])
    assert list(few["station"].values) == list(every_curve["station"].values[::every])


def test_the_model_comparison_names_each_bound_in_words_and_marks_the_runs():
    from types import SimpleNamespace

    from tropobound.report.tables import comparison_table

    rows = [
        {"filter": "gnss", "output": "zenith", "model": m, "predicted_sd_m": sd, "ratio": r}
        for m, sd, r in (("fogm", 0.0123, 0.5), ("fogm_white", 0.0150, 0.4))
    ]
    run = SimpleNamespace(comparison=pd.DataFrame(rows), model={"model": "fogm"})
    out = comparison_table(run)
    assert list(out.columns) == [
        "filter",
        "output",
        "FOGM *: predicted sd (cm)",
        "FOGM *: envelope / predicted",
        "FOGM + white: predicted sd (cm)",
        "FOGM + white: envelope / predicted",
    ]
    assert out.iloc[0].tolist() == ["gnss", "zenith", "1.230", "0.5000", "1.500", "0.4000"]
