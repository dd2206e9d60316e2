"""Validate the residual file against the data contract (rule validate_residuals)."""

from tropobound.io import gap_summary, open_residuals, write_netcdf
from tropobound.pipeline import SpectralParams
from tropobound.runlog import logged

with logged(snakemake.log[0]) as log:
    path = snakemake.input[0]
    window = snakemake.params.window
    params = SpectralParams(T1=window["T1_s"], T2=window["T2_s"])
    factor = snakemake.params.min_valid_factor
    ds = open_residuals(path, snakemake.params.variable, min_valid=lambda dt: params.min_valid(dt, factor))
    gaps = gap_summary(ds).to_dataframe()
    write_netcdf(ds, snakemake.output.data)
    gaps.to_csv(snakemake.output.gaps)
    log.info("%s: %d stations, dt = %g s; %d missing epochs in all, in %d gaps",
             path, ds.sizes["station"], ds.attrs["sample_interval_s"],
             int(gaps["n_missing"].sum()), int(gaps["n_gaps"].sum()))
