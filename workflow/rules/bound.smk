# Fleet reduction (Eq. 19) and the FOGM bound, per run: one job (the segment table, the
# envelope, the fit), so a single-station rerun starts as few processes as it can. The fit is
# a candidate (model/fit.json) until `verify` has checked it: verify writes model/fleet_model.json.


rule fit_bound:
    input:
        envelopes=batch_files(".envelope.nc"),
        segments=batch_files(".segments.csv"),
        residuals=run_input,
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
    params:
        settings=model_settings(),
        cache=cache_dir(),
    script:
        "../scripts/fit_bound.py"
