"""Concatenate the batches' segment tables into results/segments.csv (rule segments_table)."""

import pandas as pd

from tropobound.runlog import logged

with logged(snakemake.log[0]) as log:
    table = pd.concat([pd.read_csv(p) for p in snakemake.input], ignore_index=True)
    table.to_csv(snakemake.output[0], index=False)
    log.info("%d segments of %d stations", len(table), table["station"].nunique())
