"""The example filters driven by every non-fault segment of one batch (rule verify_batch)."""

from tropobound.cache import reuse_outputs


def run() -> None:
    """Run the job; its imports are here, so that a reused job does not pay them."""
    import json

    import pandas as pd

    from tropobound.io.files import read_table
    from tropobound.io.residuals import open_validated
    from tropobound.noise.models import model_from_components
    from tropobound.stages.runlog import logged
    from tropobound.stages.verify import design_filters, segment_checks

    with logged(snakemake.log[0]) as log:
        fit = json.load(open(snakemake.input.fit))
        segments = pd.concat([read_table(p) for p in snakemake.input.segments], ignore_index=True)
        with open_validated(snakemake.input.store, snakemake.params.variable) as ds:
            residuals = ds.sel(station=list(snakemake.params.stations)).load()
        designs = design_filters(model_from_components(fit["components"]), fit["sample_interval_s"])
        rows = segment_checks(
            residuals,
            segments,
            designs,
            threads=snakemake.threads,
            cache_dir=snakemake.params.cache,
            scheduler=snakemake.resources.dask_scheduler,
            bias_m=fit["bias"]["segment_mean_m"],
        )
        rows.to_csv(snakemake.output.checks, index=False)
        log.info(
            "%d segments checked; worst actual/predicted %.12g",
            rows.groupby(["station", "segment"]).ngroups,
            rows["ratio"].max() if len(rows) else float("nan"),
        )


reuse_outputs(snakemake, run, snakemake.params.cache)
