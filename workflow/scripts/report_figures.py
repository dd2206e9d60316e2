"""A run's figures that need only the fit: Figure 4, the frontier, the per-station pages (rule report_figures)."""

from tropobound.cache import reuse_outputs


def run() -> None:
    """Run the job; its imports are here, so that a reused job does not pay them."""
    from pathlib import Path

    from tropobound.config_types import section
    from tropobound.report.assemble import draw_figures
    from tropobound.report.load import load_run
    from tropobound.stages.runlog import logged

    with logged(snakemake.log[0]) as log:
        prefix = Path(snakemake.input.fit).parent.parent  # {run}model/fit.json
        report = section("report", snakemake.params.report)
        run = load_run(
            snakemake.params.name,
            prefix,
            verify=False,
            psd_files=list(snakemake.input.psd),
            summary_files=list(snakemake.input.summaries),
            residuals=(snakemake.input.store, snakemake.params.variable),
        )
        index = draw_figures(
            run,
            snakemake.output[0],
            per_page=report.per_page,
            processes=None,  # the CPUs the job may use: the Kalman check beside it ends first
            cache_dir=snakemake.params.cache,
            closest=report.closest_stations,
        )
        log.info("wrote %d figures to %s (cache: %s)", len(index), snakemake.output[0], snakemake.params.cache or "off")


reuse_outputs(snakemake, run, snakemake.params.cache)
