"""One recording: read, check, turn-on bias, log-binned two-sided PSD, Allan deviation (rule imu_spectra)."""

from tropobound.config_types import section
from tropobound.io.files import write_netcdf
from tropobound.stages.imu import read_recording, recording_spectra
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    imu = section("imu", snakemake.params.imu)
    rec = read_recording(snakemake.input[0], imu)
    rec.attrs["recording"] = snakemake.wildcards.recording
    out = recording_spectra(rec, imu, threads=snakemake.threads)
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
