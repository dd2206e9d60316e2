# Segmentation and classification (Section 3, 5.1.1, App. A) and segment PSDs (Eq. 11-13), one
# job per batch of stations, parallel inside with Dask. A batch writes each station's
# results/{run}psd/{station}.nc plus the batch's partial envelope and segment table, so the fleet
# reduction reads one file per batch.
#
# The one loop of the workflow: a batch's outputs are its stations' files, which no wildcard
# pattern of the batch can name, so each batch is its own rule (psd_batch_00000, ...); the run
# is a wildcard of each. Giving every batch one rule name needs per-batch output files instead
# of per-station ones (see README, "Rerunning one station").

for _b, _members in enumerate(batches()):

    rule:
        name:
            f"psd_batch_{batch_label(_b)}"
        input:
            "results/{run}data/residuals.nc",
        output:
            psd=[f"results/{{run}}psd/{s}.nc" for s in _members],
            envelope=f"results/{{run}}psd/batches/{batch_label(_b)}.envelope.nc",
            segments=f"results/{{run}}psd/batches/{batch_label(_b)}.segments.csv",
        log:
            f"logs/{{run}}psd/batch_{batch_label(_b)}.log",
        benchmark:
            f"results/{{run}}benchmarks/psd_batch_{batch_label(_b)}.tsv"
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
