"""The example filters against every non-fault segment and the envelope; the model with its verdict (rule verify)."""

import json

import xarray as xr

from tropobound.io.files import read_table, write_text
from tropobound.noise.models import model_from_components
from tropobound.stages.guarantee import verdict
from tropobound.stages.runlog import logged
from tropobound.stages.verify import compare_models, verify_fleet

with logged(snakemake.log[0]) as log:
    fit = json.load(open(snakemake.input.fit))
    residuals = xr.load_dataset(snakemake.input.residuals, engine="netcdf4")
    env = xr.load_dataset(snakemake.input.envelope, engine="netcdf4")
    segments = read_table(snakemake.input.segments)
    summary, record = verify_fleet(
        residuals,
        segments,
        env,
        model_from_components(fit["components"]),
        fit["sample_interval_s"],
        threads=snakemake.threads,
        cache_dir=snakemake.params.cache,
    )
    summary.to_csv(snakemake.output.summary, index=False)
    candidates = {k: model_from_components(c["components"]) for k, c in fit["candidates"].items()}
    compare_models(candidates, env, fit["sample_interval_s"]).to_csv(snakemake.output.comparison, index=False)
    write_text(json.dumps(record, indent=2), snakemake.output.record)
    write_text(json.dumps(verdict(fit, record), indent=2), snakemake.output.model)
    log.info(
        "worst actual/predicted variance ratio %.12g (%s) at %s; tropospheric part alone: worst %.4g at %s",
        record["worst_ratio"],
        "HOLDS" if record["holds"] else "BROKEN",
        record["where"],
        record["worst_tropo_ratio"],
        record["worst_tropo_where"],
    )
