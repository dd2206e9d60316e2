"""The run's exit status carries the guarantee: fail on a broken Kalman check unless allowed (rule guarantee)."""

from tropobound.cache import reuse_outputs


def run() -> None:
    """Run the job; its imports are here, so that a reused job does not pay them."""
    import json

    from tropobound.io.files import write_text
    from tropobound.records import GuaranteeRecord, checked
    from tropobound.stages.guarantee import guarantee
    from tropobound.stages.runlog import logged

    with logged(snakemake.log[0]) as log:
        models = {
            name: json.load(open(p)) for name, p in zip(snakemake.params.runs, snakemake.input.models, strict=True)
        }
        record = guarantee(models, allow_violation=snakemake.params.allow_violation)
        for w in record["warnings"]:
            log.warning(w)
        write_text(json.dumps(checked(record, GuaranteeRecord), indent=2), snakemake.output[0])
        log.info("%s", "; ".join(f"{r}: {'bounds' if v['bounds'] else 'BROKEN'}" for r, v in record["runs"].items()))


reuse_outputs(snakemake, run, snakemake.params.cache)
