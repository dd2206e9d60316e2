# The guarantee on the user's data: example Kalman filters designed with the fleet model (Eq. 4-5, 10, App. B).
# `verify` writes the model file with its verdict ("bounds"); `guarantee`, the last job of a run, makes the
# run's exit status carry it: a broken check fails the run unless verify.allow_violation is set.

for _name, _prefix, _input in runs():

    rule:
        name:
            f"verify{rule_suffix(_name)}"
        input:
            fit=f"{_prefix}model/fit.json",
            envelope=f"{_prefix}envelope.nc",
            segments=f"{_prefix}segments.csv",
            residuals=f"{_prefix}data/residuals.nc",
        output:
            summary=f"{_prefix}verify/summary.csv",
            record=f"{_prefix}verify/verify.json",
            model=f"{_prefix}model/fleet_model.json",
        log:
            f"logs/{log_dir(_name)}verify.log",
        benchmark:
            f"{_prefix}benchmarks/verify.tsv"
        conda:
            CONDA_ENV
        threads: branch_threads
        params:
            cache=cache_dir(),
        script:
            "../scripts/verify.py"


rule guarantee:
    input:
        models=[f"{_prefix}model/fleet_model.json" for _name, _prefix, _input in runs()],
        reports=["results/report/report.pdf", "results/report/summary.html"],
    output:
        "results/guarantee.json",
    log:
        "logs/guarantee.log",
    conda:
        CONDA_ENV
    params:
        runs=[_name or "default" for _name, _prefix, _input in runs()],
        allow_violation=config["verify"]["allow_violation"],
    script:
        "../scripts/guarantee.py"
