"""The monitor's exit status (rule monitor): fails, naming the stations, when a segment exceeds the deployed bound."""

import json

from tropobound.stages.monitor import verdict_message
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    summaries = {p: json.loads(open(p).read()) for p in snakemake.input.summaries}
    message, passed = verdict_message(summaries)
    log.info("%s", message)
    if not passed:
        raise SystemExit(message)
