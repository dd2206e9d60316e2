"""All recordings' spectra -> per-channel envelope -> white + FOGM + random-walk bound (rule imu_model)."""

import json

import numpy as np
import xarray as xr

from tropobound import __version__
from tropobound.io.files import write_netcdf
from tropobound.noise.bound import fit_composite
from tropobound.noise.models import model_components
from tropobound.stages.coverage import coverage_record, coverage_table, inflation_db, recording_coverage
from tropobound.stages.imu import channel_envelope, feasible_table, fit_channels, imu_model_record
from tropobound.stages.provenance import file_sha256
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    cfg = snakemake.params.imu
    specs = [xr.load_dataset(p, engine="netcdf4") for p in snakemake.input.spectra]
    env = channel_envelope(specs)
    g = cfg["bound"]["tau_grid"]
    taus = np.geomspace(float(g["min_s"]), float(g["max_s"]), int(g["n"]))
    fits = fit_channels(env, taus)
    dt = env.attrs["sample_interval_s"]

    def fit(envelope, f):
        m = fit_composite(envelope, f, dt, taus).model
        return m, m.sampled_psd(f, dt)

    folds = recording_coverage(specs, fit) if len(specs) > 1 else []
    coverage_table(folds).to_csv(snakemake.output.coverage, index=False)
    coverage = {}
    for c in fits:
        cf = [x for x in folds if x.channel == c]
        coverage[c] = coverage_record(cf, model_components, {"split": "leave one recording out"})
        db = inflation_db(cfg["bound"]["inflation"], coverage[c])
        fits[c] = fits[c].inflated(db, env["envelope"].sel(channel=c).values, env["frequency"].values, dt)
        coverage[c]["applied_db"] = db
    prov = {
        "tropobound_version": __version__,
        "config": cfg,
        "inputs": {p: file_sha256(p) for p in snakemake.input.recordings},
    }
    model = imu_model_record(fits, env, specs, cfg["datasheet"] or None, prov)
    model["inflation"] = {"setting": cfg["bound"]["inflation"], "record": "imu/coverage.csv"}
    for c, entry in model["channels"].items():
        entry["inflation_db"] = coverage[c]["applied_db"]
        entry["coverage"] = {k: v for k, v in coverage[c].items() if k != "settings"}
    env["bound"] = (
        ("channel", "frequency"),
        np.stack(
            [
                fits[str(c)].model.sampled_psd(env["frequency"].values, env.attrs["sample_interval_s"])
                for c in env["channel"].values
            ]
        ),
        {"long_name": "white + FOGM + random-walk bound (Eq. 26), sampled"},
    )
    write_netcdf(env, snakemake.output.envelope)
    feasible_table(fits).to_csv(snakemake.output.feasible, index=False)
    with open(snakemake.output.model, "w") as fh:
        json.dump(model, fh, indent=2)
    for c, r in coverage.items():
        for x in r["folds"]:
            log.info(
                "%s without %s: min margin %.3g dB at %.4g Hz, inflation %.3g dB, exceeding in %s",
                c,
                x["fold"],
                x["min_margin_db"],
                x["min_margin_frequency_hz"],
                x["inflation_needed_db"],
                x["bands_exceeding_bound_hz"],
            )
    for c, e in model["channels"].items():
        log.info(
            "%s: N0 %.4g, sigma_G %.4g, tau_G %.4g s, K %.4g (%s); margin %.3g dB",
            c,
            e["N0"],
            e["sigma_G"],
            e["tau_G_s"],
            e["K"],
            e["units"],
            e["min_margin_db"],
        )
