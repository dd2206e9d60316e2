"""Held-out coverage of the fleet bound: K folds by station, and by record year (rule coverage)."""

import json

import xarray as xr

from tropobound.io.files import write_text
from tropobound.noise.models import model_components
from tropobound.stages.coverage import coverage_record, coverage_table, fleet_coverage, offered_bound_fit
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    bound = snakemake.params.bound
    with xr.open_dataset(snakemake.input.envelopes[0], engine="netcdf4") as part:
        dt = float(part.attrs["sample_interval_s"])
    with xr.open_dataset(snakemake.input.summaries[0], engine="netcdf4") as sm:
        fit = offered_bound_fit(sm, dt, bound, snakemake.params.cache)
    folds = fleet_coverage(list(snakemake.input.summaries), snakemake.params.coverage, fit)
    coverage_table(folds).to_csv(snakemake.output.table, index=False)
    record = coverage_record(folds, model_components, {**snakemake.params.coverage, "bound_model": bound["model"]})
    write_text(json.dumps(record, indent=2), snakemake.output.record)
    for r in record["folds"]:
        log.info(
            "%s fold %s (%d held out): min margin %.3g dB at %.4g Hz, %.2f %% of frequencies exceed, inflation %.3g dB",
            r["split"],
            r["fold"],
            r["n_held_out"],
            r["min_margin_db"],
            r["min_margin_frequency_hz"],
            100 * r["fraction_exceeding_bound"],
            r["inflation_needed_db"],
        )
    log.info("inflation every fold needed: %.4g dB", record["inflation_needed_db"])
