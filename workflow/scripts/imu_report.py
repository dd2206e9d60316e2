"""The IMU report: Figure 5 per channel, Allan deviations, the feasible set, tables (rule imu_report)."""

from pathlib import Path

from tropobound.report.assemble import assemble_reports, draw_imu_figures
from tropobound.report.load import load_imu
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    imu = load_imu(Path(snakemake.input.model).parent, snakemake.input.spectra)
    draw_imu_figures(imu, snakemake.output.pages)
    out = assemble_reports([], Path(snakemake.output.pdf).parent, imu=(imu.model, snakemake.output.pages))
    log.info("wrote %s and %s", out["pdf"], out["html"])
