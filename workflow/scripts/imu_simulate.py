"""The synthetic default IMU recordings, with their generating parameters (rule imu_simulate)."""

import json

from tropobound.io.files import write_netcdf
from tropobound.stages.runlog import logged
from tropobound.synthetic.imu import default_truth, synthetic_recording

with logged(snakemake.log[0]) as log:
    p = snakemake.params.synthetic
    truth = default_truth()
    for k, path in enumerate(snakemake.output.recordings):
        rec = synthetic_recording(
            f"synthetic_{k:02d}", int(p["seed"]) + k, float(p["hours"]), float(p["rate_hz"]), truth
        )
        out = rec.rename({"signal": "imu"})
        out["imu"].attrs = {"long_name": "static IMU output", "comment": "units per channel: coordinate units"}
        write_netcdf(out, path)
        log.info("wrote %s: %d samples x %d channels", path, rec.sizes["time"], rec.sizes["channel"])
    with open(snakemake.output.truth, "w") as fh:
        json.dump(
            {
                "seed": p["seed"],
                "hours": p["hours"],
                "rate_hz": p["rate_hz"],
                "channels": truth,
                "psd": "two-sided: N**2 + B**2/(2 pi f) + (K / 2 pi f)**2, SI",
            },
            fh,
            indent=2,
        )
