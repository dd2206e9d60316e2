# Fleet reduction (Eq. 19), the coverage calibration and the FOGM bound, per run: one job (the
# calibration, the segment table, the envelope, the fit), so a single-station rerun starts as few
# processes as it can. The calibration leaves each station (or station-year) out in turn, refits the
# bound without it and scores it; the lift for `bound.coverage` at `bound.confidence` is an order
# statistic of the corrected scores or a generalized Pareto tail's (tropobound.stages.coverage). The fit is a candidate
# (model/fit.json) until `verify` has checked it: verify writes model/fleet_model.json.


rule fit_bound:
    input:
        envelopes=PLAN.batch_files(".envelope.nc"),
        summaries=PLAN.batch_files(".summary.nc"),
        segments=PLAN.batch_files(".segments.csv"),
        residuals=PLAN.run_input,
    output:
        coverage_table="results/{run}model/coverage.csv",
        coverage_units="results/{run}model/coverage_units.csv",
        coverage="results/{run}model/coverage.json",
        segments="results/{run}segments.csv",
        envelope="results/{run}envelope.nc",
        fit="results/{run}model/fit.json",
        frontier="results/{run}model/frontier.csv",
        index="results/{run}psd/stations.csv",
    log:
        "logs/{run}fit_bound.log",
    benchmark:
        "results/{run}benchmarks/fit_bound.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=1500,
        runtime=30,
    params:
        **PLAN.rule_settings("fit_bound"),
    script:
        "../scripts/fit_bound.py"


rule bound_groups:
    input:
        summaries=PLAN.batch_files(".summary.nc"),
        residuals=PLAN.run_input,
        model="results/{run}model/fleet_model.json",
    output:
        groups="results/{run}model/groups.json",
        table="results/{run}model/groups.csv",
    log:
        "logs/{run}bound_groups.log",
    benchmark:
        "results/{run}benchmarks/bound_groups.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=1500,
        runtime=30,
    params:
        **PLAN.rule_settings("bound_groups"),
    script:
        "../scripts/bound_groups.py"
