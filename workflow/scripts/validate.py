"""Validate the residual source against the data contract, one chunk of stations at a time (rule validate_residuals)."""

from tropobound.config import check_window
from tropobound.io.residuals import Plausibility, source_label, validate_to_netcdf
from tropobound.spectral.psd import max_lag_samples
from tropobound.stages.runlog import logged
from tropobound.stages.spectra import SpectralParams

with logged(snakemake.log[0]) as log:
    source = list(snakemake.input) if len(snakemake.input) > 1 else snakemake.input[0]
    window, validation = snakemake.params.window, snakemake.params.validation
    params = SpectralParams(T1=window["T1_s"], T2=window["T2_s"])
    gaps, warnings = validate_to_netcdf(
        source,
        snakemake.output.data,
        snakemake.params.variable,
        min_valid=lambda dt: params.min_valid(dt, validation["min_valid_factor"]),
        max_lag=lambda dt: max_lag_samples(params.T2, dt),
        plausibility=Plausibility.from_config(validation),
        chunk_stations=snakemake.params.chunk_stations,
        # known here first for runs from measured delays (user files are checked while the DAG is built)
        check_interval=lambda dt: check_window(params.T1, params.T2, dt),
    )
    table = gaps.to_dataframe()
    table.to_csv(snakemake.output.gaps)
    log.info(
        "%s: %d stations; %d missing epochs in all, in %d gaps; %d plausibility warnings",
        source_label(source),
        len(table),
        int(table["n_missing"].sum()),
        int(table["n_gaps"].sum()),
        len(warnings),
    )
