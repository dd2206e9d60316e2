"""All recordings' spectra -> per-channel envelope -> white + FOGM + random-walk bound (rule imu_model)."""

import json

import xarray as xr

from tropobound import __version__
from tropobound.io.files import write_netcdf
from tropobound.records import ImuModelRecord, checked
from tropobound.stages.coverage import units_table
from tropobound.stages.imu import attach_coverage, bound_channels, check_noise_levels, feasible_table, imu_model_record
from tropobound.stages.provenance import file_sha256
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    cfg = snakemake.params.imu
    specs = [xr.load_dataset(p, engine="netcdf4") for p in snakemake.input.spectra]
    check_noise_levels(specs, cfg["datasheet"] or None)
    env, fits, cals, coverage = bound_channels(specs, cfg["bound"])
    units_table(cals).to_csv(snakemake.output.coverage, index=False)
    prov = {
        "tropobound_version": __version__,
        "config": cfg,
        "inputs": {p: file_sha256(p) for p in snakemake.input.recordings},
    }
    model = imu_model_record(fits, env, specs, cfg["datasheet"] or None, prov)
    attach_coverage(model, coverage, cfg["bound"]["coverage"], cfg["bound"]["tau_grid"])
    write_netcdf(env, snakemake.output.envelope)
    feasible_table(fits).to_csv(snakemake.output.feasible, index=False)
    with open(snakemake.output.model, "w") as fh:
        json.dump(checked(model, ImuModelRecord), fh, indent=2)
    for c, r in coverage.items():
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
