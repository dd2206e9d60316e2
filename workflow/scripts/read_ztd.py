"""Measured zenith total delays to one fleet file on a uniform grid (rule read_ztd)."""

from tropobound.io.files import write_netcdf
from tropobound.io.ztd import read_ztd_files
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    cfg = snakemake.params.ztd
    ds, rejections = read_ztd_files(
        list(snakemake.input.files),
        snakemake.input.stations[0] if snakemake.input.stations else None,
        pressure_range_hpa={k: tuple(v) for k, v in cfg["pressure_range_hpa"].items()},
        barometer_faults={k: [tuple(w) for w in v] for k, v in cfg["barometer_faults"].items()},
        outlier_k=cfg["outlier_k"],
        ztd_range_m=tuple(cfg["plausible_m"]),
    )
    write_netcdf(ds, snakemake.output.ztd)
    rejections.to_csv(snakemake.output.rejections, index=False)
    for _, r in rejections.iterrows():
        log.info("%s: %d epochs or readings removed: %s", r["station"], r["count"], r["reason"])
