"""New data judged against a deployed bound: segments, exceedances, summary and page (rule monitor_check)."""

import json
from pathlib import Path

from tropobound.io.files import write_text
from tropobound.records import MonitorRecord, checked
from tropobound.report.monitor import MAX_STATION_PLOTS, monitor_page
from tropobound.stages.monitor import exceedances, monitor_fleet, read_deployed, stations_of_bundles
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    path = snakemake.input.model
    model = read_deployed(path)
    stations = stations_of_bundles(snakemake.input.bundles)
    res = monitor_fleet(stations, model, path, float(snakemake.params.confidence), keep=MAX_STATION_PLOTS)
    segments, positions, exceeding, summary = res.segments, res.positions, res.exceeding, res.summary
    segments.to_csv(snakemake.output.segments, index=False)
    exceedances(segments).to_csv(snakemake.output.exceedances, index=False)
    write_text(json.dumps(checked(summary, MonitorRecord), indent=2), snakemake.output.summary)
    write_text(
        monitor_page(segments, summary, model, exceeding, positions, Path(snakemake.output.page).parent),
        snakemake.output.page,
    )
    log.info("%s", summary["statement"])
    log.info(
        "%d stations: %d exceed (%s), %d too short to judge",
        summary["n_stations"],
        len(summary["exceeding_stations"]),
        ", ".join(summary["exceeding_stations"][:20]),
        len(summary["too_short_stations"]),
    )
