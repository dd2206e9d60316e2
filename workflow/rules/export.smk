# The bound in the form the user's filter reads (tropobound.stages.export): the tropospheric model as (sigma, tau),
# discrete (phi, q), RTKLIB's random walk and a white + random-walk pair; the IMU model as kalibr's and VINS-Fusion's
# white + random-walk pairs. Each export bounds the model at every frequency and is Kalman-checked.


rule export_model:
    input:
        model="results/{run}model/fit.json",  # beside the model's own Kalman check, not after it
        envelope="results/{run}envelope.nc",
        segments="results/{run}segments.csv",
        store=PLAN.residual_store,
        validation="results/{run}data/validation.json",
    output:
        PLAN.export_targets("results/{run}"),
    log:
        "logs/{run}export_model.log",
    benchmark:
        "results/{run}benchmarks/export_model.tsv"
    conda:
        CONDA_ENV
    threads: branch_threads
    resources:
        mem_mb=1500,
        runtime=lambda wc, attempt: int((10 + len(PLAN.stations()) * PLAN.config_years() / 20) * attempt),
        dask_scheduler=config["dask"]["scheduler"],
    params:
        **PLAN.rule_settings("export_model"),
    script:
        "../scripts/export_model.py"


rule export_imu:
    input:
        model="results/imu/model.json",
        envelope="results/imu/envelope.nc",
        recordings=list(PLAN.imu_recordings().values()),
    output:
        PLAN.imu_export_targets(),
    log:
        "logs/imu/export.log",
    benchmark:
        "results/benchmarks/export_imu.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=2000,
        runtime=30,
    params:
        **PLAN.rule_settings("export_imu"),
    script:
        "../scripts/export_imu.py"
