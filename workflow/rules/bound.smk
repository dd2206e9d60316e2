# Fleet reduction (Eq. 19) and the FOGM bound, per run: one job (the segment table, the
# envelope, the fit), so a single-station rerun starts as few processes as it can. The fit is
# a candidate (model/fit.json) until `verify` has checked it: verify writes model/fleet_model.json.

for _name, _prefix, _input in runs():

    rule:
        name:
            f"fit_bound{rule_suffix(_name)}"
        input:
            envelopes=[f"{_prefix}psd/batches/{batch_label(b)}.envelope.nc" for b in range(len(batches()))],
            segments=[f"{_prefix}psd/batches/{batch_label(b)}.segments.csv" for b in range(len(batches()))],
            residuals=_input,
        output:
            segments=f"{_prefix}segments.csv",
            envelope=f"{_prefix}envelope.nc",
            fit=f"{_prefix}model/fit.json",
            frontier=f"{_prefix}model/frontier.csv",
        log:
            f"logs/{log_dir(_name)}fit_bound.log",
        benchmark:
            f"{_prefix}benchmarks/fit_bound.tsv"
        conda:
            CONDA_ENV
        params:
            settings=model_settings(),
        script:
            "../scripts/fit_bound.py"
