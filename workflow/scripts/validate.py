"""Validate the residual source against the data contract, one chunk of stations at a time (rule validate_residuals).

Without an input of the run's own, the embedded synthetic default fleet is generated first (chunk by chunk) and is
the source. The stages read the source itself afterwards, or the validated copy when the rule makes one
(`Plan.copies_input`, tropobound.plan).
"""

import json
import os

from tropobound.config import check_window
from tropobound.config_types import section
from tropobound.io.files import write_text
from tropobound.io.residuals import source_label, validate_source
from tropobound.stages.parallel import THREADS, fan_out
from tropobound.stages.runlog import logged
from tropobound.stages.spectra import SpectralParams


def simulate(data: str, truth_path: str, synthetic: dict, log) -> str:
    """Write the synthetic default fleet (netCDF) and its truth (JSON); return the fleet's path."""
    from tropobound.synthetic.fleet import truth_to_json, write_fleet

    args = {k: synthetic[k] for k in ("seed", "n_stations", "year", "sample_interval_s", "days")}
    truth = write_fleet(data, **args)
    source = "tropobound.synthetic.generate_fleet(seed={seed}, n_stations={n_stations}, year={year})".format(**args)
    write_text(json.dumps({"generator": source, "stations": truth_to_json(truth)}, indent=1), truth_path)
    log.info("wrote the synthetic default fleet: %d stations", len(truth))
    return data


with logged(snakemake.log[0]) as log:
    if "synthetic" in snakemake.output.keys():
        source = simulate(snakemake.output.synthetic, snakemake.output.truth, snakemake.params.synthetic, log)
    else:
        source = list(snakemake.input) if len(snakemake.input) > 1 else snakemake.input[0]
    window = section("window", snakemake.params.window)
    validation = section("validation", snakemake.params.validation)
    params = SpectralParams(T1=window.T1_s, T2=window.T2_s)
    gaps, warnings = validate_source(
        source,
        snakemake.output.get("validated_copy"),
        snakemake.params.variable,
        **params.contract_limits(validation),
        chunk_stations=snakemake.params.chunk_stations,
        # known here first for runs from measured delays (user files are checked while the DAG is built)
        check_interval=lambda dt: check_window(params.T1, params.T2, dt),
        # always on this machine's threads: validation reads the input where it is
        map_chunks=lambda f, starts: fan_out(f, starts, snakemake.threads, THREADS),
    )
    table = gaps.to_dataframe()
    table.to_csv(snakemake.output.gaps)
    record = {
        "source": source_label(source),
        # what the report reads when it is not told (a set of files is always copied)
        "store": os.path.abspath(source) if isinstance(source, str) else None,
        "variable": snakemake.params.variable,
        "copy": snakemake.output.get("validated_copy"),
        "n_stations": len(table),
        "sample_interval_s": gaps.attrs["sample_interval_s"],
        "n_missing": int(table["n_missing"].sum()),
        "n_gaps": int(table["n_gaps"].sum()),
        "plausibility_warnings": warnings,
    }
    write_text(json.dumps(record, indent=2), snakemake.output.record)
    log.info(
        "%s: %d stations; %d missing epochs in all, in %d gaps; %d plausibility warnings; %s",
        record["source"],
        record["n_stations"],
        record["n_missing"],
        record["n_gaps"],
        len(warnings),
        f"validated copy {record['copy']}" if record["copy"] else "read in place by the stages (no copy)",
    )
