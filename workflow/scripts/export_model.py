"""A run's bound in the forms a GNSS engine reads: RTKLIB's random walk, a white + random-walk pair (rule export_model).

tropobound.stages.export.export_troposphere, what tropobound.export runs too, between reading and writing.
"""

import json
from pathlib import Path

import xarray as xr

from tropobound.config_types import section
from tropobound.io.files import read_table
from tropobound.io.residuals import open_validated
from tropobound.stages.export import export_troposphere
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    model = json.loads(open(snakemake.input.model).read())
    env = xr.load_dataset(snakemake.input.envelope, engine="netcdf4")
    segments = read_table(snakemake.input.segments)
    with open_validated(snakemake.input.store, snakemake.params.variable) as residuals:  # read a chunk at a time
        res = export_troposphere(
            model,
            env,
            segments,
            residuals,
            section("bound.filter", snakemake.params.filter),
            section("export", snakemake.params.export),
            threads=snakemake.threads,
            scheduler=snakemake.resources.dask_scheduler,
        )
    res.write(Path(snakemake.output[0]).parent)  # the rule's outputs (tropobound.plan): the export's files
    log.info("%s", res.record["price"])
    for name, form in res.record["forms"].items():
        if c := form["kalman_check"]:  # the model's own is rule verify's
            log.info(
                "%s: Kalman check worst actual/predicted %.12g (%s)",
                name,
                c["worst_ratio"],
                "HOLDS" if c["holds"] else "BROKEN",
            )
