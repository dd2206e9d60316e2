"""Validate the residual file against the data contract (rule validate_residuals)."""

from tropobound.config import check_window
from tropobound.io.files import write_netcdf
from tropobound.io.residuals import Plausibility, gap_summary, open_residuals
from tropobound.spectral.psd import max_lag_samples
from tropobound.stages.runlog import logged
from tropobound.stages.spectra import SpectralParams

with logged(snakemake.log[0]) as log:
    path = snakemake.input[0]
    window, validation = snakemake.params.window, snakemake.params.validation
    params = SpectralParams(T1=window["T1_s"], T2=window["T2_s"])
    ds = open_residuals(
        path,
        snakemake.params.variable,
        min_valid=lambda dt: params.min_valid(dt, validation["min_valid_factor"]),
        max_lag=lambda dt: max_lag_samples(params.T2, dt),
        plausibility=Plausibility.from_config(validation),
    )
    # known here first for runs from measured delays (user files are checked while the DAG is built)
    check_window(params.T1, params.T2, ds.attrs["sample_interval_s"])
    gaps = gap_summary(ds).to_dataframe()
    write_netcdf(ds, snakemake.output.data)
    gaps.to_csv(snakemake.output.gaps)
    log.info(
        "%s: %d stations, dt = %g s; %d missing epochs in all, in %d gaps",
        path,
        ds.sizes["station"],
        ds.attrs["sample_interval_s"],
        int(gaps["n_missing"].sum()),
        int(gaps["n_gaps"].sum()),
    )
