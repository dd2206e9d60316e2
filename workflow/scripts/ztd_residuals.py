"""Residuals ZTD - model for one tropospheric model (rule ztd_residuals)."""

import xarray as xr

from tropobound.io.files import write_netcdf
from tropobound.stages.runlog import logged
from tropobound.troposphere import GPT2w, ztd_residuals

with logged(snakemake.log[0]) as log:
    model = snakemake.wildcards.model
    grid = GPT2w(snakemake.params.grid) if snakemake.params.grid else None
    ds = xr.load_dataset(snakemake.input[0], engine="netcdf4")
    res = ztd_residuals(ds, model, grid)
    write_netcdf(res, snakemake.output[0])
    log.info(
        "%s residuals: mean %s m, std %s m per station",
        model,
        res["residual"].mean("time").round(4).values.tolist(),
        res["residual"].std("time").round(4).values.tolist(),
    )
