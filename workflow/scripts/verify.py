"""The envelope's check and the batches' reduced; the model with its verdict; the models compared (rule verify)."""

from tropobound.cache import reuse_outputs


def run() -> None:
    """Run the job; its imports are here, so that a reused job does not pay them."""
    import json

    import xarray as xr

    from tropobound.io.files import read_table, write_text
    from tropobound.noise.bias import bias_bounds
    from tropobound.noise.models import model_from_components
    from tropobound.records import ModelRecord, VerifyRecord, checked
    from tropobound.stages.guarantee import verdict
    from tropobound.stages.runlog import logged
    from tropobound.stages.verify import compare_models, design_filters, reduce_checks

    with logged(snakemake.log[0]) as log:
        fit = json.load(open(snakemake.input.fit))
        dt = fit["sample_interval_s"]
        model = model_from_components(fit["components"])
        env = xr.load_dataset(snakemake.input.envelope, engine="netcdf4")
        segments = read_table(snakemake.input.segments)
        designs = design_filters(model, dt)
        batches = [read_table(p) for p in snakemake.input.batches]
        summary, record = reduce_checks(
            env, model, dt, designs, batches, int(segments["in_envelope"].sum()), fit["bias"]
        )
        bias_bounds(segments)[1].to_csv(snakemake.output.bias, index=False)
        summary.to_csv(snakemake.output.summary, index=False)
        candidates = {k: model_from_components(c["components"]) for k, c in fit["candidates"].items()}
        compare_models(candidates, env, dt, designs={fit["model"]: designs}).to_csv(
            snakemake.output.comparison, index=False
        )
        write_text(json.dumps(checked(record, VerifyRecord), indent=2), snakemake.output.record)
        write_text(json.dumps(checked(verdict(fit, record), ModelRecord), indent=2), snakemake.output.model)
        b = record["bias"]
        log.info(
            "bias bound %.4g m (segment means), %.4g m (T1 windows); means kept: model alone worst %.4g, "
            "plus bias term worst %.6g",
            b["segment_mean_m"],
            b["window_mean_m"],
            b.get("model_alone", {}).get("worst_ratio", float("nan")),
            b.get("model_plus_bias_term", {}).get("worst_ratio", float("nan")),
        )
        log.info(
            "worst actual/predicted variance ratio %.12g (%s) at %s; tropospheric part alone: worst %.4g at %s",
            record["worst_ratio"],
            "HOLDS" if record["holds"] else "BROKEN",
            record["where"],
            record["worst_tropo_ratio"],
            record["worst_tropo_where"],
        )


reuse_outputs(snakemake, run, snakemake.params.cache)
