# The guarantee on the user's data: example Kalman filters designed with the fleet model (Eq. 4-5, 10, App. B).
# `verify_batch` drives the filters with each batch's segments; `verify` adds the envelope's check, reduces
# the batches and writes the model file with its verdict ("bounds"); `guarantee`, the last job of a run, makes
# the run's exit status carry it: a broken check fails the run unless verify.allow_violation is set.


rule verify_batch:
    input:
        fit="results/{run}model/fit.json",
        segments="results/{run}psd/batches/{batch}.segments.csv",
        residuals="results/{run}data/residuals.nc",
    output:
        "results/{run}verify/batches/{batch}.csv",
    log:
        "logs/{run}verify/batch_{batch}.log",
    benchmark:
        "results/{run}benchmarks/verify_batch_{batch}.tsv"
    conda:
        CONDA_ENV
    threads: branch_threads
    resources:
        mem_mb=psd_batch_mem_mb,
        runtime=psd_batch_runtime,
        dask_scheduler=config["dask"]["scheduler"],
    params:
        stations=batch_members,
        cache=cache_dir(),
    script:
        "../scripts/verify_batch.py"


rule verify:
    input:
        fit="results/{run}model/fit.json",
        envelope="results/{run}envelope.nc",
        segments="results/{run}segments.csv",
        batches=lambda wc: [f"results/{wc.run}verify/batches/{b}.csv" for b in batch_labels()],
    output:
        summary="results/{run}verify/summary.csv",
        record="results/{run}verify/verify.json",
        comparison="results/{run}verify/model_comparison.csv",
        model="results/{run}model/fleet_model.json",
    log:
        "logs/{run}verify.log",
    benchmark:
        "results/{run}benchmarks/verify.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=1500,
        runtime=30,
    script:
        "../scripts/verify.py"


rule guarantee:
    input:
        models=[f"{_prefix}model/fleet_model.json" for _name, _prefix, _input in runs()],
        reports=["results/report/report.pdf", "results/report/summary.html"],
    output:
        "results/guarantee.json",
    log:
        "logs/guarantee.log",
    conda:
        CONDA_ENV
    params:
        runs=[_name or "default" for _name, _prefix, _input in runs()],
        allow_violation=config["verify"]["allow_violation"],
    script:
        "../scripts/guarantee.py"
