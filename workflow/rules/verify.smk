# The guarantee on the user's data: example Kalman filters designed with the fleet model (Eq. 4-5, 10, App. B).
# `verify_batch` drives the filters with the segments of a group of PSD batches (at least
# VERIFY_MIN_STATIONS stations a job, see tropobound.plan.Plan.verify_groups); `verify` adds the envelope's check, reduces
# the batches and writes the model file with its verdict ("bounds"); `guarantee`, the last job of a run, makes
# the run's exit status carry it: a broken check fails the run unless verify.allow_violation is set.


rule verify_batch:
    input:
        fit="results/{run}model/fit.json",
        segments=PLAN.verify_group_segments,
        store=PLAN.residual_store,
        validation="results/{run}data/validation.json",
    output:
        checks="results/{run}verify/batches/{batch}.csv",
    log:
        "logs/{run}verify/batch_{batch}.log",
    benchmark:
        "results/{run}benchmarks/verify_batch_{batch}.tsv"
    conda:
        CONDA_ENV
    threads: branch_threads
    resources:
        mem_mb=1500,
        runtime=lambda wc, attempt: int((10 + len(PLAN.verify_group_members(wc)) * PLAN.config_years() / 10) * attempt),
        dask_scheduler=config["dask"]["scheduler"],
    params:
        **PLAN.rule_settings("verify_batch"),
    script:
        "../scripts/verify_batch.py"


rule verify:
    input:
        fit="results/{run}model/fit.json",
        envelope="results/{run}envelope.nc",
        segments="results/{run}segments.csv",
        batches=lambda wc: [f"results/{wc.run}verify/batches/{b}.csv" for b in PLAN.verify_groups()],
    output:
        summary="results/{run}verify/summary.csv",
        record="results/{run}verify/verify.json",
        comparison="results/{run}verify/model_comparison.csv",
        bias="results/{run}verify/bias.csv",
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
    params:
        **PLAN.rule_settings("verify"),
    script:
        "../scripts/verify.py"


rule guarantee:
    input:
        models=[f"{_prefix}model/fleet_model.json" for _name, _prefix, _input in PLAN.runs()],
        reports=["results/report/report.pdf", "results/report/summary.html"],
    output:
        "results/guarantee.json",
    log:
        "logs/guarantee.log",
    conda:
        CONDA_ENV
    resources:
        mem_mb=500,
        runtime=5,
    params:
        **PLAN.rule_settings("guarantee"),
    script:
        "../scripts/guarantee.py"
