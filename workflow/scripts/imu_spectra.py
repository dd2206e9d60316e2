"""One recording: read, check, turn-on bias, log-binned two-sided PSD, Allan deviation (rule imu_spectra)."""

from tropobound.io.files import write_netcdf
from tropobound.io.imu import ImuLimits, read_imu
from tropobound.stages.imu import ImuSpectraParams, spectra
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    cfg = snakemake.params.imu
    rec = read_imu(snakemake.input[0], cfg["variable"], cfg["channel_units"] or None, ImuLimits(**cfg["limits"]))
    rec.attrs["recording"] = snakemake.wildcards.recording
    ps = ImuSpectraParams.from_config(cfg["psd"])
    out = spectra(rec, ps, int(cfg["allan"]["min_clusters"]), threads=snakemake.threads)
    write_netcdf(out, snakemake.output[0])
    log.info(
        "%s: %d samples at %g s, %d channels (%s); turn-on biases %s",
        snakemake.input[0],
        rec.sizes["time"],
        out.attrs["sample_interval_s"],
        rec.sizes["channel"],
        ", ".join(map(str, rec["source_units"].values)),
        ", ".join(f"{c}={b:.4g}" for c, b in zip(out["channel"].values, out["turn_on_bias"].values)),
    )
