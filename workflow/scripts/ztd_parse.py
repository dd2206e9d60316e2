"""One group of measured-delay files to rows and a summary (rule ztd_parse)."""

from tropobound.stages.gridding import parse_files, write_parsed
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    rows, summary = parse_files(list(snakemake.input), list(snakemake.params.file_numbers))
    write_parsed(rows, summary, snakemake.output.rows, snakemake.output.summary)
    log.info("%d files, %d stations, %d epochs", len(summary["files"]), len(summary["stations"]), len(rows))
