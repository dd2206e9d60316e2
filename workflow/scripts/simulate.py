"""Generate the embedded synthetic default fleet (rule simulate_default_fleet)."""

import json

from tropobound.io.files import write_netcdf
from tropobound.stages.runlog import logged
from tropobound.synthetic.fleet import generate_fleet, truth_to_json

with logged(snakemake.log[0]) as log:
    p = snakemake.params.synthetic
    ds, truth = generate_fleet(
        seed=p["seed"],
        n_stations=p["n_stations"],
        year=p["year"],
        sample_interval_s=p["sample_interval_s"],
        days=p["days"],
    )
    write_netcdf(ds, snakemake.output.data)
    with open(snakemake.output.truth, "w") as fh:
        json.dump({"generator": ds.attrs["source"], "stations": truth_to_json(truth)}, fh, indent=1)
    log.info("wrote %d stations x %d epochs", ds.sizes["station"], ds.sizes["time"])
