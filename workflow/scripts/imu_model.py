"""All recordings' spectra -> per-channel envelope -> white + FOGM + random-walk bound (rule imu_model)."""

import json

import xarray as xr

from tropobound import __version__
from tropobound.io.files import write_netcdf
from tropobound.stages.coverage import units_table
from tropobound.stages.fit import grid_edge_warning
from tropobound.stages.imu import bound_channels, check_noise_levels, feasible_table, imu_model_record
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
    model["coverage_requested"] = cfg["bound"]["coverage"]
    model["coverage_reached"] = min(coverage[c]["coverage_reached"] for c in coverage)
    model["n_units"] = max(coverage[c]["n_units"] for c in coverage)
    model["held_out"] = "recording"
    model["warnings"] = [coverage[c]["warning"] for c in coverage if coverage[c]["warning"]]
    for c, e in model["channels"].items():
        edge = grid_edge_warning(e["tau_G_s"], cfg["bound"]["tau_grid"], "imu.bound.tau_grid", f"{c}: tau_G")
        e["warnings"] = [edge] if edge else []
        model["warnings"] += e["warnings"]
    for c, entry in model["channels"].items():
        entry["inflation_db"] = coverage[c]["lift_db"]
        entry["coverage"] = coverage[c]
    write_netcdf(env, snakemake.output.envelope)
    feasible_table(fits).to_csv(snakemake.output.feasible, index=False)
    with open(snakemake.output.model, "w") as fh:
        json.dump(model, fh, indent=2)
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
