"""Calibrated coverage of the fleet bound: each station (or station-year) held out in turn (rule coverage)."""

import json

import xarray as xr

from tropobound.io.files import write_text
from tropobound.stages.coverage import coverage_record, coverage_table, fleet_coverage, offered_bound_fit, units_table
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    with xr.open_dataset(snakemake.input.envelopes[0], engine="netcdf4") as part:
        dt = float(part.attrs["sample_interval_s"])
    with xr.open_dataset(snakemake.input.summaries[0], engine="netcdf4") as sm:
        fit = offered_bound_fit(sm, dt, snakemake.params.bound, snakemake.params.cache)
    cal = fleet_coverage(
        list(snakemake.input.summaries),
        fit,
        coverage=snakemake.params.level,
        by_year=snakemake.params.by_year,
        strict=snakemake.params.strict,
    )
    coverage_table([cal]).to_csv(snakemake.output.table, index=False)
    units_table([cal]).to_csv(snakemake.output.units, index=False)
    record = coverage_record(cal)
    write_text(json.dumps(record, indent=2), snakemake.output.record)
    log.info("%s", record["statement"])
    log.info(
        "%d of %d units set the envelope somewhere (refitted); rank %d, quantile %.3g dB, lift %.3g dB",
        record["units_setting_envelope"],
        record["n_units"],
        record["rank"],
        record["quantile_db"],
        record["applied_db"],
    )
    if record["warning"]:
        log.warning("%s", record["warning"])
