# Input data: the synthetic default fleet, measured zenith delays to residuals, validation.


rule simulate_default_fleet:
    output:
        data=SYNTHETIC_INPUT,
        truth=SYNTHETIC_TRUTH,
    log:
        "logs/simulate_default_fleet.log",
    benchmark:
        "results/benchmarks/simulate_default_fleet.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=1000,
        runtime=lambda wc, attempt: int((10 + config["synthetic"]["n_stations"] / 100) * attempt),
    params:
        synthetic=config["synthetic"],
    script:
        "../scripts/simulate.py"


rule read_ztd:
    input:
        files=ztd_files(),
        stations=[config["ztd"]["stations_csv"]] if config["ztd"]["stations_csv"] else [],
    output:
        ztd=ZTD,
        rejections="results/ztd/rejections.csv",
    log:
        "logs/read_ztd.log",
    benchmark:
        "results/benchmarks/read_ztd.tsv"
    conda:
        CONDA_ENV
    params:
        ztd=config["ztd"],
    script:
        "../scripts/read_ztd.py"


rule ztd_residuals:
    input:
        ZTD,
    output:
        "results/residuals/{model}.nc",
    log:
        "logs/ztd_residuals_{model}.log",
    benchmark:
        "results/benchmarks/ztd_residuals_{model}.tsv"
    wildcard_constraints:
        model="mops|gpt2w|saastamoinen_met",
    conda:
        CONDA_ENV
    params:
        grid=gpt2w_grid(),
    script:
        "../scripts/ztd_residuals.py"


rule validate_residuals:
    input:
        run_input,
    output:
        **validation_outputs(),
    log:
        "logs/{run}validate_residuals.log",
    benchmark:
        "results/{run}benchmarks/validate_residuals.tsv"
    conda:
        CONDA_ENV
    # the chunks' checks run side by side (the copy, when one is made, is written by one thread)
    threads: 2
    resources:
        mem_mb=1500,
        runtime=lambda wc, attempt: int((10 + len(stations()) * config_years() / 60) * attempt),
    params:
        chunk_stations=16,
        variable=source_variable,
        window=config["window"],
        validation=config["validation"],
    script:
        "../scripts/validate.py"
