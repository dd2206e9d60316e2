"""PDF and HTML reports of every run (rule report)."""

from tropobound.report import build_reports, load_run
from tropobound.runlog import logged

with logged(snakemake.log[0]) as log:
    runs = [load_run(name, prefix) for name, prefix in snakemake.params.runs]
    out = build_reports(runs, "results/report", processes=snakemake.threads)
    log.info("wrote %s, %s and %d figures", out["pdf"], out["html"], len(out["figures"]))
