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


for _name, _prefix, _input in runs():

    rule:
        name:
            f"validate_residuals{rule_suffix(_name)}"
        input:
            _input,
        output:
            data=f"{_prefix}data/residuals.nc",
            gaps=f"{_prefix}data/gaps.csv",
        log:
            f"logs/{log_dir(_name)}validate_residuals.log",
        benchmark:
            f"{_prefix}benchmarks/validate_residuals.tsv"
        conda:
            CONDA_ENV
        params:
            variable="residual" if _name else config["variable"],
            window=config["window"],
            validation=config["validation"],
        script:
            "../scripts/validate.py"
