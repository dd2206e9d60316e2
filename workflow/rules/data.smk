# Input data: measured zenith delays to residuals; validation (which generates the synthetic default fleet
# first when the run has no input of its own).


# Measured delays, scattered (tropobound.stages.gridding): each group of files is parsed by one job,
# the fleet's grid is planned from the groups' summaries, and each station batch (the PSD batches')
# is gridded from the groups that hold its stations and turned into residuals per model.


rule ztd_parse:
    input:
        PLAN.ztd_group_files,
    output:
        rows="results/ztd/parsed/{group}.parquet",
        summary="results/ztd/parsed/{group}.json",
    log:
        "logs/ztd/parse_{group}.log",
    benchmark:
        "results/benchmarks/ztd_parse_{group}.tsv"
    conda:
        CONDA_ENV
    resources:
        # one file in memory at a time: about 300 MB plus 5 bytes per byte of the largest file's text
        mem_mb=lambda wc, attempt: int((300 + 5 * PLAN.ztd_group_text_mb(wc, largest=True)) * attempt),
        runtime=lambda wc, attempt: int((5 + PLAN.ztd_group_text_mb(wc) / 20) * attempt),
    params:
        # split_at: row groups cut where the batches' chunks start, so a chunk of a batch reads its own rows only
        **PLAN.rule_settings("ztd_parse"),
    script:
        "../scripts/ztd_parse.py"


rule ztd_plan:
    input:
        summaries=expand("results/ztd/parsed/{group}.json", group=PLAN.ztd_group_labels()) if PLAN.from_ztd() else [],
        stations=[PLAN.stations_csv()] if config["ztd"]["stations_csv"] else [],
    output:
        "results/ztd/grid.json",
    log:
        "logs/ztd/plan.log",
    conda:
        CONDA_ENV
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        **PLAN.rule_settings("ztd_plan"),
    script:
        "../scripts/ztd_plan.py"


rule ztd_grid:
    input:
        plan="results/ztd/grid.json",
        rows=PLAN.ztd_batch_rows,
    output:
        ztd="results/ztd/batches/{batch}.nc",
        rejections="results/ztd/batches/{batch}.rejections.csv",
    log:
        "logs/ztd/grid_{batch}.log",
    benchmark:
        "results/benchmarks/ztd_grid_{batch}.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=lambda wc, attempt: int((400 + 6 * len(PLAN.batch_members(wc)) * PLAN.config_years()) * attempt),
        runtime=lambda wc, attempt: int((5 + len(PLAN.batch_members(wc)) * PLAN.config_years() / 10) * attempt),
    params:
        **PLAN.rule_settings("ztd_grid"),
    script:
        "../scripts/ztd_grid.py"


rule ztd_rejections:
    input:
        expand("results/ztd/batches/{batch}.rejections.csv", batch=PLAN.batch_labels()) if PLAN.from_ztd() else [],
    output:
        "results/ztd/rejections.csv",
    log:
        "logs/ztd/rejections.log",
    conda:
        CONDA_ENV
    resources:
        mem_mb=500,
        runtime=10,
    script:
        "../scripts/ztd_rejections.py"


rule ztd_residuals:
    input:
        "results/ztd/batches/{batch}.nc",
    output:
        "results/residuals/{model}/{batch}.nc",
    log:
        "logs/ztd/residuals_{model}_{batch}.log",
    benchmark:
        "results/benchmarks/ztd_residuals_{model}_{batch}.tsv"
    wildcard_constraints:
        model="mops|gpt2w|saastamoinen_met",
    conda:
        CONDA_ENV
    resources:
        mem_mb=lambda wc, attempt: int((600 + 3 * len(PLAN.batch_members(wc)) * PLAN.config_years()) * attempt),
        runtime=lambda wc, attempt: int((10 + len(PLAN.batch_members(wc)) * PLAN.config_years() / 10) * attempt),
    params:
        **PLAN.rule_settings("ztd_residuals"),
    script:
        "../scripts/ztd_residuals.py"


rule residuals:
    """Only the reading: measured delays to every run's residuals and the rejections (`snakemake residuals`)."""
    input:
        [f for m in config["ztd"]["models"] for f in PLAN.residual_batches(m)] if PLAN.from_ztd() else [],
        ["results/ztd/rejections.csv"] if PLAN.from_ztd() else [],


rule validate_residuals:
    input:
        PLAN.validation_input,
    output:
        **PLAN.validation_outputs(),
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
        runtime=lambda wc, attempt: int((10 + len(PLAN.stations()) * PLAN.config_years() / 60) * attempt),
    params:
        **PLAN.rule_settings("validate_residuals"),
        chunk_stations=16,
    script:
        "../scripts/validate.py"
