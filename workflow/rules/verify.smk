# The guarantee on the user's data: example Kalman filters designed with the fleet model (Eq. 4-5, 10, App. B).


rule verify:
    input:
        model="results/model/fleet_model.json",
        envelope="results/envelope.nc",
        segments="results/segments.csv",
        residuals=VALIDATED,
    output:
        summary="results/verify/summary.csv",
        record="results/verify/verify.json",
    conda:
        CONDA_ENV
    log:
        "logs/verify.log",
    benchmark:
        "results/benchmarks/verify.tsv"
    script:
        "../scripts/verify.py"
