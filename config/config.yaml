# tropobound configuration. Every key is described in config/README.md and
# validated against workflow/schemas/config.schema.yaml (which also holds the defaults).

# Residual file (netCDF, see the data contract in README.md). Empty: use the
# embedded synthetic default fleet, generated into resources/.
residuals: ""
# Name of the residual variable in that file.
variable: residual

synthetic:
  seed: 2018
  n_stations: 100
  year: 2018
  sample_interval_s: 300
  days: null          # null: the whole year

window:
  T1_s: 64800         # 18 h: mission duration (longest commercial flight, paper Section 4.3)
  T2_s: 129600        # 36 h = 2 T1: end of the taper (ratio of the paper's Figure 2)

psd:
  estimator: prewhitened   # or "direct" (plain Eq. 13 on the gapped sample ACF)
  pad_factor: 4
  batch_size: 20           # stations per PSD job
  threads: 2               # Dask threads per PSD job

validation:
  min_valid_factor: 10     # a station needs >= factor * T2/dt valid samples

bound:
  tau_criterion: min_sigma # min_sigma | min_log_excess | fixed
  tau_s: null              # the tau for "fixed"
  tau_grid:
    min_s: 600
    max_s: 1000000
    n: 200
