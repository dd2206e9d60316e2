"""Calibrate and fit the bound (rule fit_bound).

Segment table and fleet envelope (Eq. 19), then tropobound.stages.fleet.fit_fleet (the held-out coverage
calibration, the bound lifted to it, the model record: what tropobound.fit_bound runs too), written.
"""

import json

import pandas as pd
import xarray as xr

from tropobound.config_types import section
from tropobound.io.files import read_table, write_netcdf, write_text
from tropobound.io.products import station_index
from tropobound.records import CoverageRecord, ModelRecord, checked
from tropobound.stages.coverage import coverage_table, units_table
from tropobound.stages.fit import fleet_envelope, frontier_table
from tropobound.stages.fleet import fit_fleet
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    cfg = section("", snakemake.params.settings)
    cache = snakemake.params.cache
    parts = [xr.load_dataset(p, engine="netcdf4") for p in snakemake.input.envelopes]
    env = fleet_envelope(parts)
    tables = [read_table(p) for p in snakemake.input.segments]
    segs = pd.concat(tables, ignore_index=True)
    segs.to_csv(snakemake.output.segments, index=False)
    station_index(snakemake.input.segments, tables).to_csv(snakemake.output.index, index=False)
    dt = float(parts[0].attrs["sample_interval_s"])

    res = fit_fleet(
        env,
        segs,
        list(snakemake.input.summaries),
        dt,
        cfg,
        by_year=snakemake.params.by_year,
        input_path=snakemake.input.residuals,
        cache_dir=cache,
    )
    fit, out, coverage, record = res.fit, res.envelope, res.coverage, res.record
    coverage_table([res.calibration]).to_csv(snakemake.output.coverage_table, index=False)
    units_table([res.calibration]).to_csv(snakemake.output.coverage_units, index=False)
    write_text(json.dumps(checked(coverage, CoverageRecord), indent=2), snakemake.output.coverage)
    log.info("%s", coverage["statement"])
    if coverage["warning"]:
        log.warning("%s", coverage["warning"])
    write_netcdf(out, snakemake.output.envelope)
    frontier_table(fit).to_csv(snakemake.output.frontier, index=False)
    write_text(json.dumps(checked(record, ModelRecord), indent=2), snakemake.output.fit)
    log.info(
        "%s bound: sigma = %.4f m, tau = %.0f s (%.2f h), white %.3g m2/Hz, min margin %.3g dB at %.4g Hz, "
        "driven by %s; %d of %d units set the envelope somewhere (refitted); rank %d, lift %.3g dB",
        fit.kind,
        fit.sigma,
        fit.tau,
        fit.tau / 3600,
        fit.white_level,
        fit.min_margin_db,
        fit.margin_frequency,
        record["driving_station"],
        coverage["units_setting_envelope"],
        coverage["n_units"],
        coverage["rank"],
        coverage["applied_db"],
    )
    for w in record["warnings"]:
        log.warning("%s", w)
