# The monitor (README: "Monitoring a deployed bound"): the run's data, estimated as a fit estimates it
# (rule psd_batch), judged against a deployed model (`monitor.model`) that no rule writes or refits.
# monitor_check writes the tables and the page; the target `monitor` fails when a segment exceeds, so
# `snakemake monitor` exits non-zero and the tables stay (they are monitor_check's outputs).


rule monitor_check:
    input:
        bundles=PLAN.batch_files(".nc"),
        model=PLAN.monitor_model,
    output:
        segments="results/{run}monitor/segments.csv",
        exceedances="results/{run}monitor/exceedances.csv",
        summary="results/{run}monitor/summary.json",
        page="results/{run}monitor/monitor.html",
        assets=directory("results/{run}monitor/assets"),
    log:
        "logs/{run}monitor.log",
    conda:
        CONDA_ENV
    resources:
        mem_mb=1500,
        runtime=30,
    params:
        **PLAN.rule_settings("monitor_check"),
    script:
        "../scripts/monitor.py"


rule monitor:
    input:
        summaries=[f"{prefix}monitor/summary.json" for _name, prefix, _input in PLAN.runs()],
    log:
        "logs/monitor_verdict.log",
    conda:
        CONDA_ENV
    resources:
        mem_mb=500,
        runtime=5,
    script:
        "../scripts/monitor_verdict.py"
