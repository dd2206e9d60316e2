"""Residuals ZTD - model of one station batch for one tropospheric model (rule ztd_residuals)."""

import xarray as xr

from tropobound.errors import InputError
from tropobound.io.files import write_netcdf
from tropobound.io.residuals import residual_encoding
from tropobound.stages.runlog import logged
from tropobound.troposphere import GPT2w, ztd_residuals

with logged(snakemake.log[0]) as log:
    model = snakemake.wildcards.model
    grid = GPT2w(snakemake.params.grid) if snakemake.params.grid else None
    ds = xr.load_dataset(snakemake.input[0], engine="netcdf4")
    try:
        res = ztd_residuals(ds, model, grid)
    except ValueError as exc:
        raise InputError(snakemake.input[0], str(exc)) from exc
    write_netcdf(res, snakemake.output[0], {"residual": residual_encoding(res.sizes["time"])})
    log.info(
        "%s residuals of %d stations: median of the stations' mean %.4f m, of their sd %.4f m",
        model,
        res.sizes["station"],
        float(res["residual"].mean("time").median()),
        float(res["residual"].std("time").median()),
    )
