"""PDF and HTML reports of every run (rule report)."""

from tropobound.cache import reuse_outputs


def run() -> None:
    """Run the job; its imports are here, so that a reused job does not pay them."""
    import json
    from pathlib import Path

    from tropobound.cache import trim
    from tropobound.report.assemble import assemble_reports
    from tropobound.report.load import load_summary
    from tropobound.stages.runlog import logged

    with logged(snakemake.log[0]) as log:
        runs = [
            load_summary(name, prefix, f"{prefix}report/pages", groups=snakemake.params.groups)
            for name, prefix in snakemake.params.runs
        ]
        imu = None
        if snakemake.input.imu:
            imu = (json.loads(open(snakemake.input.imu[0]).read()), snakemake.input.imu[1])
        out = assemble_reports(runs, Path(snakemake.output.pdf).parent, imu=imu, processes=snakemake.threads)
        trim(snakemake.params.cache, snakemake.params.cache_max_mb)
        log.info("wrote %s, %s and %d figures", out["pdf"], out["html"], len(out["figures"]))


reuse_outputs(snakemake, run, snakemake.params.cache)
