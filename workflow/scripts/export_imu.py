"""The IMU bound in the form kalibr, OpenVINS and VINS-Fusion read: a white + random walk per kind (rule export_imu).

tropobound.stages.export.export_imu, what tropobound.export runs too, between reading and writing.
"""

import json
from pathlib import Path

import xarray as xr

from tropobound.config_types import section
from tropobound.stages.export import export_imu, recordings_of
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    model = json.loads(open(snakemake.input.model).read())
    env = xr.load_dataset(snakemake.input.envelope, engine="netcdf4")
    recordings = recordings_of(list(snakemake.input.recordings), section("imu", snakemake.params.imu))
    res = export_imu(model, env, recordings, section("export", snakemake.params.export))
    res.write(Path(snakemake.output[0]).parent)  # the rule's outputs (tropobound.plan): the export's files
    for kind, k in res.record["kinds"].items():
        log.info(
            "%s: noise density %.6g %s, random walk %.6g %s",
            kind,
            k["noise_density"],
            k["units"]["noise_density"],
            k["random_walk"],
            k["units"]["random_walk"],
        )
    c = res.record["kalman_check"]["export"]
    log.info(
        "Kalman check: worst actual/predicted %.12g at %s (%s)",
        c["worst_ratio"],
        c["where"],
        "HOLDS" if c["holds"] else "BROKEN",
    )
