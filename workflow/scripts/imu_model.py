"""All recordings' spectra -> per-channel envelope -> white + FOGM + random-walk bound (rule imu_model)."""

import json

import numpy as np
import xarray as xr

from tropobound import __version__
from tropobound.io.files import write_netcdf
from tropobound.stages.imu import channel_envelope, feasible_table, fit_channels, imu_model_record
from tropobound.stages.provenance import file_sha256
from tropobound.stages.runlog import logged

with logged(snakemake.log[0]) as log:
    cfg = snakemake.params.imu
    specs = [xr.load_dataset(p, engine="netcdf4") for p in snakemake.input.spectra]
    env = channel_envelope(specs)
    g = cfg["bound"]["tau_grid"]
    fits = fit_channels(env, np.geomspace(float(g["min_s"]), float(g["max_s"]), int(g["n"])))
    prov = {
        "tropobound_version": __version__,
        "config": cfg,
        "inputs": {p: file_sha256(p) for p in snakemake.input.recordings},
    }
    model = imu_model_record(fits, env, specs, cfg["datasheet"] or None, prov)
    env["bound"] = (
        ("channel", "frequency"),
        np.stack(
            [
                fits[str(c)].model.sampled_psd(env["frequency"].values, env.attrs["sample_interval_s"])
                for c in env["channel"].values
            ]
        ),
        {"long_name": "white + FOGM + random-walk bound (Eq. 26), sampled"},
    )
    write_netcdf(env, snakemake.output.envelope)
    feasible_table(fits).to_csv(snakemake.output.feasible, index=False)
    with open(snakemake.output.model, "w") as fh:
        json.dump(model, fh, indent=2)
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
