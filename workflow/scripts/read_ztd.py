"""Measured zenith total delays to one fleet file on a uniform grid (rule read_ztd)."""

from tropobound.io import write_netcdf
from tropobound.readers import suominet_fleet
from tropobound.runlog import logged

with logged(snakemake.log[0]) as log:
    cfg = snakemake.params.ztd
    ds, rejections = suominet_fleet(
        snakemake.input.files, snakemake.input.stations,
        pressure_range_hpa={k: tuple(v) for k, v in cfg["pressure_range_hpa"].items()},
        barometer_faults={k: [tuple(w) for w in v] for k, v in cfg["barometer_faults"].items()},
        outlier_k=cfg["outlier_k"])
    write_netcdf(ds, snakemake.output.ztd)
    rejections.to_csv(snakemake.output.rejections, index=False)
    for _, r in rejections.iterrows():
        log.info("%s: %d epochs or readings removed: %s", r["station"], r["count"], r["reason"])
