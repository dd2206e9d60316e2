"""One bound per group of stations or seasons besides the global one (rule bound_groups)."""

import json

import pandas as pd

from tropobound.config import group_settings
from tropobound.config_types import section
from tropobound.io.files import write_text
from tropobound.io.residuals import open_source
from tropobound.stages.coverage import offered_bound_fit
from tropobound.stages.groups import fleet_groups, read_unit_envelopes, station_coordinates, station_groups
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    settings = group_settings(snakemake.params.groups)
    p = snakemake.params
    calibration = {"coverage": p.level, "confidence": p.confidence, "tail": p.tail, "margin_db": p.margin_db}
    bound = section("bound", p.bound | calibration)
    summaries = read_unit_envelopes(snakemake.input.summaries, settings)
    model = json.loads(open(snakemake.input.model).read())
    dt = float(model["sample_interval_s"])
    members = None
    if settings.by != "season":
        with open_source(snakemake.input.residuals) as ds:
            members = station_groups(station_coordinates(ds), settings, snakemake.input.residuals)
    rows = fleet_groups(
        summaries,
        settings,
        members,
        offered_bound_fit(summaries[0], dt, bound, p.cache),
        global_model=model,
        coverage=bound.coverage,
        margin_db=bound.margin_db,
        by_year=p.by_year,
        dt=dt,
        confidence=bound.confidence,
        tail=bound.tail,
    )
    if settings.by == "season":
        excluded = sum(int(s.attrs.get("season_pieces_excluded", 0)) for s in summaries)
        rows[0]["season_pieces_excluded"] = excluded
    write_text(json.dumps(rows, indent=2), snakemake.output.groups)
    table = pd.DataFrame([{k: v for k, v in r.items() if k not in ("stations", "components")} for r in rows])
    table.insert(2, "n_stations", [len(r["stations"]) for r in rows])
    table.to_csv(snakemake.output.table, index=False)
    for r in rows:
        log.info(
            "%s: %d stations, sigma %.2f cm, tau %.2f h, coverage reached %s%s",
            r["name"],
            len(r["stations"]),
            100 * r["sigma_m"],
            r["tau_s"] / 3600,
            r["coverage_reached"],
            " (the global bound: " + r["warning"] + ")" if r.get("fallback") else "",
        )
