"""One batch of stations on the fleet's grid, every rejection counted (rule ztd_grid)."""

from tropobound.io.files import write_netcdf, write_text
from tropobound.io.residuals import residual_encoding
from tropobound.stages.gridding import GridPlan, grid_batch, parsed_loader
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    screen = dict(snakemake.params.screen)
    ds, rejections = grid_batch(
        parsed_loader(list(snakemake.input.rows)),
        GridPlan.from_json(snakemake.input.plan),
        list(snakemake.params.stations),
        pressure_range_hpa={k: tuple(v) for k, v in screen["pressure_range_hpa"].items()},
        barometer_faults={k: [tuple(w) for w in v] for k, v in screen["barometer_faults"].items()},
        outlier_k=screen["outlier_k"],
        ztd_range_m=tuple(screen["ztd_range_m"]),
    )
    # one chunk per station, not deflated, as the residual stores (io.residuals.residual_encoding)
    write_netcdf(ds, snakemake.output.ztd, {v: residual_encoding(ds.sizes["time"]) for v in ds.data_vars})
    write_text(rejections.to_csv(index=False), snakemake.output.rejections)
    for _, r in rejections.iterrows():
        log.info("%s: %d epochs or readings removed: %s", r["station"], r["count"], r["reason"])
