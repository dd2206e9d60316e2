"""One group of measured-delay files to rows and a summary (rule ztd_parse)."""

from tropobound.stages.gridding import parse_group
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    summary = parse_group(
        list(snakemake.input),
        list(snakemake.params.file_numbers),
        snakemake.output.rows,
        snakemake.output.summary,
        split_at=list(snakemake.params.split_at),
    )
    log.info("%d files, %d stations, %d epochs", len(summary["files"]), len(summary["stations"]), summary["n_rows"])
