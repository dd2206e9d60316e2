"""Calibrate and fit the bound (rule fit_bound).

Segment table, fleet envelope (Eq. 19), the held-out coverage calibration, the bound lifted to its calibrated
coverage, frontier and model record.
"""

import json

import pandas as pd
import xarray as xr

from tropobound.io.files import read_table, write_netcdf, write_text
from tropobound.io.products import station_index
from tropobound.noise.bias import bias_bounds
from tropobound.stages.coverage import (
    calibrate_fleet,
    coverage_record,
    coverage_table,
    margin_db_setting,
    units_table,
)
from tropobound.stages.fit import (
    bound_constraints,
    conservatism_steps,
    coverage_fields,
    criteria_compared,
    fleet_envelope,
    fleet_model,
    fleet_model_record,
    frontier_table,
    grid_edge_warning,
)
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    cfg = snakemake.params.settings
    cache = snakemake.params.cache
    parts = [xr.load_dataset(p, engine="netcdf4") for p in snakemake.input.envelopes]
    env = fleet_envelope(parts)
    tables = [read_table(p) for p in snakemake.input.segments]
    segs = pd.concat(tables, ignore_index=True)
    segs.to_csv(snakemake.output.segments, index=False)
    station_index(snakemake.input.segments, tables).to_csv(snakemake.output.index, index=False)
    dt = float(parts[0].attrs["sample_interval_s"])

    cal = calibrate_fleet(
        list(snakemake.input.summaries), dt, cfg["bound"], by_year=snakemake.params.by_year, cache_dir=cache
    )
    coverage_table([cal]).to_csv(snakemake.output.coverage_table, index=False)
    units_table([cal]).to_csv(snakemake.output.coverage_units, index=False)
    coverage = coverage_record(cal)
    write_text(json.dumps(coverage, indent=2), snakemake.output.coverage)
    log.info("%s", coverage["statement"])
    if coverage["warning"]:
        log.warning("%s", coverage["warning"])

    margin = margin_db_setting(cfg["bound"]["margin_db"])
    lift = float(coverage["applied_db"]) + margin
    fit, out, candidates = fleet_model(env, dt, cfg["bound"], cache_dir=cache, inflation_db=lift)
    record = fleet_model_record(
        fit,
        out,
        dt,
        n_stations=int(segs["station"].nunique()),
        n_segments=int(segs["in_envelope"].sum()),
        input_path=snakemake.input.residuals,
        config=cfg,
        candidates=candidates,
    )
    record["bias"] = bias_bounds(segs)[0] | {"window_s": float(cfg["window"]["T1_s"])}
    record.update(coverage_fields(coverage, margin))
    edge = "" if fit.criterion == "fixed" else grid_edge_warning(fit.tau, cfg["bound"]["tau_grid"], "bound.tau_grid")
    record["warnings"] += [edge] if edge else []
    confidence = float(cfg["psd"]["confidence"])
    configured = candidates[cfg["bound"]["model"]]
    record["conservatism"] = conservatism_steps(
        env, dt, cfg["bound"], configured, confidence, coverage["applied_db"], margin
    )
    f_c, e_c = bound_constraints(env)
    record["tau_criteria"] = criteria_compared(e_c, f_c, dt, cfg["bound"], lift, cache_dir=cache)
    write_netcdf(out, snakemake.output.envelope)
    frontier_table(fit).to_csv(snakemake.output.frontier, index=False)
    write_text(json.dumps(record, indent=2), snakemake.output.fit)
    log.info(
        "%s bound: sigma = %.4f m, tau = %.0f s (%.2f h), white %.3g m2/Hz, min margin %.3g dB at %.4g Hz, "
        "driven by %s; %d of %d units set the envelope somewhere (refitted); rank %d, lift %.3g dB",
        fit.kind,
        fit.sigma,
        fit.tau,
        fit.tau / 3600,
        fit.white_level,
        fit.min_margin_db,
        fit.margin_frequency,
        record["driving_station"],
        coverage["units_setting_envelope"],
        coverage["n_units"],
        coverage["rank"],
        coverage["applied_db"],
    )
    for w in record["warnings"]:
        log.warning("%s", w)
