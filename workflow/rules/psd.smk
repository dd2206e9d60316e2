# Segmentation and classification (Section 3, 5.1.1, App. A) and segment PSDs (Eq. 11-13), one job per batch of stations, parallel inside with Dask.
# A batch writes each station's results/psd/{station}.nc plus the batch's partial
# envelope and segment table, so the fleet reduction reads one file per batch.

for _b, _members in enumerate(batches()):

    rule:
        name:
            f"psd_batch_{batch_label(_b)}"
        input:
            VALIDATED,
        output:
            psd=[f"results/psd/{s}.nc" for s in _members],
            envelope=f"results/psd/batches/{batch_label(_b)}.envelope.nc",
            segments=f"results/psd/batches/{batch_label(_b)}.segments.csv",
        params:
            stations=_members,
            window=config["window"],
            psd=config["psd"],
            segmentation=config["segmentation"],
            classification=config["classification"],
        threads: config["psd"]["threads"]
        conda:
            CONDA_ENV
        log:
            f"logs/psd/batch_{batch_label(_b)}.log",
        benchmark:
            f"results/benchmarks/psd_batch_{batch_label(_b)}.tsv"
        script:
            "../scripts/psd_batch.py"
