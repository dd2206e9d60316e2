"""Every batch's rejections in one table (rule ztd_rejections)."""

import pandas as pd

from tropobound.io.files import read_table, write_text
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    table = pd.concat([read_table(p) for p in snakemake.input], ignore_index=True)
    write_text(table.to_csv(index=False), snakemake.output[0])
    log.info("%d stations, %d epochs or readings removed", table["station"].nunique(), int(table["count"].sum()))
