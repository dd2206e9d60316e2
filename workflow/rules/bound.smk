# Fleet reduction (Eq. 19) and the FOGM bound.


rule segments_table:
    input:
        [f"results/psd/batches/{batch_label(b)}.segments.csv" for b in range(len(batches()))],
    output:
        "results/segments.csv",
    conda:
        CONDA_ENV
    log:
        "logs/segments_table.log",
    script:
        "../scripts/segments_table.py"


rule fit_bound:
    input:
        envelopes=[f"results/psd/batches/{batch_label(b)}.envelope.nc" for b in range(len(batches()))],
        segments="results/segments.csv",
        residuals=residuals_path(),
    output:
        envelope="results/envelope.nc",
        model="results/model/fleet_model.json",
        frontier="results/model/frontier.csv",
    params:
        config=config,
    conda:
        CONDA_ENV
    log:
        "logs/fit_bound.log",
    benchmark:
        "results/benchmarks/fit_bound.tsv"
    script:
        "../scripts/fit_bound.py"
