# Segmentation and classification (Section 3, 5.1.1, App. A) and segment PSDs (Eq. 11-13), one
# job per batch of stations, parallel inside with Dask. A batch writes each station's
# {run}psd/{station}.nc plus the batch's partial envelope and segment table, so the fleet
# reduction reads one file per batch.

for _name, _prefix, _input in runs():
    for _b, _members in enumerate(batches()):

        rule:
            name:
                f"psd_batch_{batch_label(_b)}{rule_suffix(_name)}"
            input:
                f"{_prefix}data/residuals.nc",
            output:
                psd=[f"{_prefix}psd/{s}.nc" for s in _members],
                envelope=f"{_prefix}psd/batches/{batch_label(_b)}.envelope.nc",
                segments=f"{_prefix}psd/batches/{batch_label(_b)}.segments.csv",
            log:
                f"logs/{log_dir(_name)}psd/batch_{batch_label(_b)}.log",
            benchmark:
                f"{_prefix}benchmarks/psd_batch_{batch_label(_b)}.tsv"
            conda:
                CONDA_ENV
            threads: config["psd"]["threads"]
            params:
                stations=_members,
                window=config["window"],
                psd=psd_settings(),
                segmentation=config["segmentation"],
                classification=config["classification"],
            script:
                "../scripts/psd_batch.py"
