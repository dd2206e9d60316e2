"""All recordings' spectra -> per-channel envelope -> white + FOGM + random-walk bound (rule imu_model).

tropobound.stages.imu.fit_imu, what tropobound.imu.fit runs too, between reading and writing.
"""

import json

import xarray as xr

from tropobound.config_types import section
from tropobound.io.files import write_netcdf
from tropobound.records import ImuModelRecord, checked
from tropobound.stages.coverage import units_table
from tropobound.stages.imu import feasible_table, fit_imu
from tropobound.stages.provenance import file_sha256
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    imu = section("imu", snakemake.params.imu)
    specs = [xr.load_dataset(p, engine="netcdf4") for p in snakemake.input.spectra]
    res = fit_imu(specs, imu, {p: file_sha256(p) for p in snakemake.input.recordings})
    model = res.record
    units_table(res.calibrations).to_csv(snakemake.output.coverage, index=False)
    write_netcdf(res.envelope, snakemake.output.envelope)
    feasible_table(res.fits).to_csv(snakemake.output.feasible, index=False)
    with open(snakemake.output.model, "w") as fh:
        json.dump(checked(model, ImuModelRecord), fh, indent=2)
    for c, r in res.coverage.items():
        log.info("%s: %s", c, r["statement"])
    for w in model["warnings"]:
        log.warning("%s", w)
    for c, e in model["channels"].items():
        log.info(
            "%s: N0 %.4g, sigma_G %.4g, tau_G %.4g s, K %.4g (%s); margin %.3g dB",
            c,
            e["N0"],
            e["sigma_G"],
            e["tau_G_s"],
            e["K"],
            e["units"],
            e["min_margin_db"],
        )
