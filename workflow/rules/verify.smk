# The guarantee on the user's data: example Kalman filters designed with the fleet model (Eq. 4-5, 10, App. B).

for _name, _prefix, _input in runs():

    rule:
        name:
            f"verify{rule_suffix(_name)}"
        input:
            model=f"{_prefix}model/fleet_model.json",
            envelope=f"{_prefix}envelope.nc",
            segments=f"{_prefix}segments.csv",
            residuals=f"{_prefix}data/residuals.nc",
        output:
            summary=f"{_prefix}verify/summary.csv",
            record=f"{_prefix}verify/verify.json",
        params:
            cache=cache_dir(),
        threads: branch_threads()
        conda:
            CONDA_ENV
        log:
            f"logs/{log_dir(_name)}verify.log",
        benchmark:
            f"{_prefix}benchmarks/verify.tsv"
        script:
            "../scripts/verify.py"
