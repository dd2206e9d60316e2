"""Run the example filters against every non-fault segment and the envelope (rule verify)."""

import json

import pandas as pd
import xarray as xr

from tropobound.pipeline import verify_fleet
from tropobound.runlog import logged

with logged(snakemake.log[0]) as log:
    model = json.load(open(snakemake.input.model))
    residuals = xr.load_dataset(snakemake.input.residuals, engine="netcdf4")
    env = xr.load_dataset(snakemake.input.envelope, engine="netcdf4")
    segments = pd.read_csv(snakemake.input.segments)
    summary, record = verify_fleet(residuals, segments, env, model["sigma_m"], model["tau_s"],
                                   model["sample_interval_s"], threads=snakemake.threads,
                                   cache_dir=snakemake.params.cache)
    summary.to_csv(snakemake.output.summary, index=False)
    with open(snakemake.output.record, "w") as fh:
        json.dump(record, fh, indent=2)
    log.info("worst actual/predicted variance ratio %.12g (%s) at %s; tropospheric part alone: worst %.4g at %s",
             record["worst_ratio"], "HOLDS" if record["holds"] else "BROKEN", record["where"],
             record["worst_tropo_ratio"], record["worst_tropo_where"])
