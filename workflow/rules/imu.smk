# Inertial sensors (Section 5.2): static recordings -> periodogram PSDs and Allan deviations ->
# white + FOGM + random-walk bound per channel. Target: `snakemake --cores 2 imu`.


rule imu_simulate:
    output:
        recordings=[f"resources/imu/{r}.nc" for r in PLAN.imu_synthetic_names()],
        truth="resources/imu/truth.json",
    log:
        "logs/imu/simulate.log",
    benchmark:
        "results/benchmarks/imu_simulate.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=1500,
        runtime=30,
    params:
        **PLAN.rule_settings("imu_simulate"),
    script:
        "../scripts/imu_simulate.py"


rule imu_spectra:
    input:
        lambda wc: PLAN.imu_recordings()[wc.recording],
    output:
        "results/imu/spectra/{recording}.nc",
    log:
        "logs/imu/spectra/{recording}.log",
    benchmark:
        "results/benchmarks/imu_spectra/{recording}.tsv"
    conda:
        CONDA_ENV
    threads: config["imu"]["threads"]
    resources:
        mem_mb=3000,
        runtime=60,
    params:
        **PLAN.rule_settings("imu_spectra"),
    script:
        "../scripts/imu_spectra.py"


rule imu_model:
    input:
        spectra=PLAN.imu_spectra_files(),
        recordings=list(PLAN.imu_recordings().values()),
    output:
        model="results/imu/model.json",
        envelope="results/imu/envelope.nc",
        feasible="results/imu/feasible.csv",
        coverage="results/imu/coverage.csv",
    log:
        "logs/imu/model.log",
    benchmark:
        "results/benchmarks/imu_model.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=1500,
        runtime=30,
    params:
        **PLAN.rule_settings("imu_model"),
    script:
        "../scripts/imu_model.py"


rule imu_report:
    input:
        model="results/imu/model.json",
        envelope="results/imu/envelope.nc",
        feasible="results/imu/feasible.csv",
        spectra=PLAN.imu_spectra_files(),
    output:
        pages=directory("results/imu/report/pages"),
        pdf=report("results/imu/report/report.pdf", caption="../report/imu.rst", category="IMU"),
        html=report("results/imu/report/summary.html", caption="../report/imu.rst", category="IMU"),
    log:
        "logs/imu/report.log",
    benchmark:
        "results/benchmarks/imu_report.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=2000,
        runtime=30,
    script:
        "../scripts/imu_report.py"


rule imu:
    input:
        "results/imu/model.json",
        PLAN.imu_export_targets(),
        "results/imu/report/report.pdf",
        "results/imu/report/summary.html",
