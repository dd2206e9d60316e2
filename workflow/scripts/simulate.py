"""Generate the embedded synthetic default fleet, chunk by chunk (rule simulate_default_fleet)."""

import json

from tropobound.io.files import write_text
from tropobound.stages.runlog import logged
from tropobound.synthetic.fleet import truth_to_json, write_fleet

with logged(snakemake.log[0]) as log:
    p = snakemake.params.synthetic
    args = {k: p[k] for k in ("seed", "n_stations", "year", "sample_interval_s", "days")}
    truth = write_fleet(snakemake.output.data, **args)
    source = "tropobound.synthetic.generate_fleet(seed={seed}, n_stations={n_stations}, year={year})".format(**args)
    write_text(json.dumps({"generator": source, "stations": truth_to_json(truth)}, indent=1), snakemake.output.truth)
    log.info("wrote %d stations", len(truth))
