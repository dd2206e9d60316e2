# Segmentation and classification (Section 3, 5.1.1, App. A) and segment PSDs (Eq. 11-13), one
# job per batch of stations (one rule, `psd_batch`, the batch a wildcard), parallel inside with
# Dask. A batch writes its stations' PSDs as one netCDF4 file with a group per station, plus its
# partial envelope and segment table, so the fleet reduction reads one small file per batch, and the
# report's summary of it (station envelopes, Figure 4's curves), so the report rereads no PSD.


rule psd_batch:
    input:
        store=PLAN.batch_store,
        validation="results/{run}data/validation.json",
    output:
        psd="results/{run}psd/batches/{batch}.nc",
        envelope="results/{run}psd/batches/{batch}.envelope.nc",
        segments="results/{run}psd/batches/{batch}.segments.csv",
        summary="results/{run}psd/batches/{batch}.summary.nc",
    log:
        "logs/{run}psd/batch_{batch}.log",
    benchmark:
        "results/{run}benchmarks/psd_batch_{batch}.tsv"
    conda:
        CONDA_ENV
    threads: config["psd"]["threads"]
    resources:
        mem_mb=PLAN.psd_batch_mem_mb,
        runtime=PLAN.psd_batch_runtime,
        dask_scheduler=config["dask"]["scheduler"],
    params:
        **PLAN.rule_settings("psd_batch"),
    script:
        "../scripts/psd_batch.py"
