# Input data: the synthetic default fleet and the validation of any residual file.


rule simulate_default_fleet:
    output:
        data=SYNTHETIC_INPUT,
        truth=SYNTHETIC_TRUTH,
    params:
        synthetic=config["synthetic"],
    conda:
        CONDA_ENV
    log:
        "logs/simulate_default_fleet.log",
    benchmark:
        "results/benchmarks/simulate_default_fleet.tsv"
    script:
        "../scripts/simulate.py"


rule validate_residuals:
    input:
        residuals_path(),
    output:
        data=VALIDATED,
        gaps="results/data/gaps.csv",
    params:
        variable=config["variable"],
        window=config["window"],
        min_valid_factor=config["validation"]["min_valid_factor"],
    conda:
        CONDA_ENV
    log:
        "logs/validate_residuals.log",
    benchmark:
        "results/benchmarks/validate_residuals.tsv"
    script:
        "../scripts/validate.py"
