"""The fleet's grid and station coordinates from every parsed group's summary (rule ztd_plan)."""

from tropobound.stages.gridding import plan_grid, read_summary
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    plan = plan_grid(
        [read_summary(p) for p in snakemake.input.summaries],
        snakemake.input.stations[0] if snakemake.input.stations else None,
        expected=list(snakemake.params.stations),
    )
    plan.to_json(snakemake.output[0])
    log.info("%s: %d stations, %s to %s every %g s", plan.source, len(plan.coords), plan.start, plan.end, plan.step_s)
