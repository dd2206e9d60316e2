# Fleet reduction (Eq. 19) and the FOGM bound, per run: one job (the segment table, the
# envelope, the fit), so a single-station rerun starts as few processes as it can. The fit is
# a candidate (model/fit.json) until `verify` has checked it: verify writes model/fleet_model.json.
# `coverage` calibrates it: each station (or station-year) left out in turn, the bound refitted
# without it and scored on it; the rank quantile of the scores at `bound.coverage` is the lift
# the offered model gets (split-conformal; tropobound.stages.coverage).


rule coverage:
    input:
        envelopes=PLAN.batch_files(".envelope.nc"),
        summaries=PLAN.batch_files(".summary.nc"),
    output:
        table="results/{run}model/coverage.csv",
        units="results/{run}model/coverage_units.csv",
        record="results/{run}model/coverage.json",
    log:
        "logs/{run}coverage.log",
    benchmark:
        "results/{run}benchmarks/coverage.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=1500,
        runtime=30,
    params:
        **PLAN.rule_settings("coverage"),
    script:
        "../scripts/coverage.py"


rule fit_bound:
    input:
        envelopes=PLAN.batch_files(".envelope.nc"),
        segments=PLAN.batch_files(".segments.csv"),
        residuals=PLAN.run_input,
        coverage="results/{run}model/coverage.json",
    output:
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
