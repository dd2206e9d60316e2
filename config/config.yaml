# tropobound configuration. Every key is described in config/README.md and
# validated against workflow/schemas/config.schema.yaml (which also holds the defaults).

# Residual file (netCDF, see the data contract in README.md). Empty: use the
# embedded synthetic default fleet, generated into resources/.
residuals: ""
# Name of the residual variable in that file.
variable: residual

# Measured zenith total delays (SuomiNet .plt files): when `files` matches any file, the
# workflow forms residuals ZTD - model for each of `models` and fits one bound per model,
# under results/{model}/ (see config/suominet.yaml).
ztd:
  files: []                # glob patterns
  stations_csv: ""         # station, lat_deg, lon_deg, height_m (ellipsoidal)
  models: [mops, gpt2w]    # mops | gpt2w | saastamoinen_met
  gpt2w_grid: ""           # a gpt2_5w.grd file (needed for gpt2w; gives mops its geoid)
  pressure_range_hpa: {}   # per station [min, max]: barometer readings outside are errors
  barometer_faults: {}     # per station [[start, end], ...]: known faulty barometer
  outlier_k: 6             # ZTD outliers: > k robust sd from a 1-day running median
  plausible_m: [1.0, 3.0]  # ZTD outside this range (m) is rejected per epoch, counted as "implausible"
  group_mb: 500            # text (MB) read per parsing job; the files are cut into jobs of this much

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
  confidence: 0            # 0: the envelope of the Eq. 13 estimates (the paper's); p: of their upper p limits (a priced extra step)
  batch_size: auto         # stations per PSD job: auto (about n/16 within 50..256, / years) or a number
  threads: 1               # Dask threads per PSD job

segmentation:
  method: changepoint      # or "none": the whole record is one segment
  block_s: 21600           # 6 h sub-windows of the variance change-point search
  min_corr_times: 10       # a segment spans >= 10 correlation times (Section 5.1.1)
  min_length_T2: 4         # ... and >= 4 T2

classification:
  fault_block_s: 21600         # 6 h block means for the mean-step (fault) search
  fault_min_step_m: 0.05       # smallest mean step called a fault
  fault_k_sigma: 5             # ... and its significance under the station's correlated noise
  fault_method: changepoint    # changepoint | glr (matched filter: more power, but cuts real weather; see README)
  fault_glr_block_s: 3600      # glr: 1 h block means
  fault_glr_threshold: 6       # glr: threshold on |z| (1 false fault per 100 synthetic station-years)
  fault_edge_k_sigma: 0        # glr: each edge alone, in the step's direction (0: edges agree in sign)
  fault_max_duration_s: 2592000  # 30 d: longer shifts are regimes, not transients
  wss_trend_t: 3               # variance-trend t-statistic above which a segment is not wss
  eq3_max_ratio: 0.1           # Eq. 3: tau |d ln R/dt| below this is "slow", above it a fault
  unstable_cost_ratio: 0.3     # power law fits the PSD 3x better than a FOGM: unstable (1/f^n)

validation:
  min_valid_factor: 10     # a station needs >= factor * T2/dt valid samples
  max_abs_m: 3.0           # a residual beyond this (m) is an error: larger than a whole zenith delay
  max_robust_sd_m: 0.5     # a station whose robust sd exceeds this (m) is an error (units?)
  min_robust_sd_m: 0.003   # ... below this (3 mm) an error too: metres labelled as cm or mm?

verify:
  allow_violation: false   # true: a broken Kalman check is reported but the run exits 0

bound:
  model: fogm              # fogm (the paper's) | fogm_white (FOGM + white noise, the white part in R)
  tau_criterion: min_sigma # min_sigma | min_log_excess | min_predicted_variance (by bound.filter) | fixed
  tau_s: null              # the tau for "fixed"
  tau_grid:
    min_s: 600
    max_s: 1000000
    n: 200
  # The probability that a new station of the same population (a new year of a fleet station, when
  # years are held out) has a true PSD below the bound at every frequency of the fit, held with
  # `confidence` for the stations fitted: each station held out in turn, its score corrected for its
  # estimates' noise, then order statistics (Wilks) or, beyond them, a generalized Pareto tail
  # (e.g. 0.9999). The paper's bound is the floor. null: the paper's bound.
  coverage: 0.95
  confidence: 0.95         # of the statement, for these stations (a tolerance limit: 95/95 by default)
  coverage_strict: false   # true: a level the stations cannot support is an error, not a warning (from 0.99 always)
  tail:                    # the tail beyond the order statistics
    per_sqrt_n: 2.5        # the tail is the 2.5 sqrt(n) largest scores of n (25 of 100), at most a quarter of them
    min_exceedances: 15    # at least this many above the threshold (a tail fit needs four times as many stations)
    max_shape: 0.0         # GPD shape bound of the scores in dB: 0, no heavier than exponential (a power-law PSD tail)
  margin_db: 0             # a fixed margin (dB) on top, its price in sigma stated in the model record
  filter:                  # the user's filter, for tau_criterion min_predicted_variance (the worked example)
    interval_s: null       # measurement interval, s (null: the data's)
    sigma_range_m: 0.05    # white ranging noise sd, m
    mission_s: 64800       # the variance is predicted at the end of this mission (s)
  # One bound per group besides the global one (model/groups.json), e.g. {by: latitude}, {by: season},
  # {by: climate} (Koeppen-Geiger), {by: column, column: region}; edges / seasons optional. null: none.
  groups: null

coverage:                  # the calibration's units (model/coverage*.csv, coverage.json)
  by_year: true            # station-years instead of stations when the record spans two record years

monitor:                   # `tropobound monitor MODEL` / `snakemake monitor`: new data against a deployed bound
  model: null              # a deployed fleet_model.json, copied out of results/ (never rewritten)
  confidence: 0.99         # family-wise per station: a station that follows the model alarms with probability <= 0.01

report:
  closest_stations: 24     # per-station pages for the stations closest to the bound (plus every fault / unstable one)
  per_page: 8              # stations per page

dask:
  scheduler: threads       # where the PSD and Kalman-check tasks run: threads in each job, or tcp://host:port

cache:                     # content-addressed results downstream of the fit (see config/README.md)
  enabled: true
  dir: results/cache
  max_mb: 2000             # least recently used entries are dropped beyond this

imu:                       # static IMU recordings -> white + FOGM + random-walk bound (`snakemake imu`)
  recordings: []           # glob patterns of .nc / .csv / .rda recordings; empty: the synthetic default
  variable: imu            # netCDF variable (time, channel)
  channel_units: {}        # CSV/.rda: channel name (or gyro / accel) -> unit, where the file has none
  datasheet: "STIM300 (10 g accel)"  # row of the package's datasheet table drawn in black; "" for none
  in_report: false         # true: results/report/report.pdf gains the IMU section (and runs it)
  threads: 2               # Dask threads per recording (channels in parallel)
  limits:                  # a static recording beyond these (SI) is refused: wrong units?
    max_gyro_rad_s: 35     # 2000 deg/s, the largest common full scale
    max_accel_m_s2: 200    # about 20 g
    max_interval_s: 1.0    # IMUs run at 1 Hz or faster: a longer interval is refused (ms labelled s?)
    gravity_range: [0.5, 2.0]  # a static accelerometer triad's mean norm, in g (m/s2 labelled g reads 9.8)
  synthetic:
    seed: 2026
    n_recordings: 5
    hours: 2.0             # the paper's runs are 10 h; 2 h keeps the demo quick
    rate_hz: 125
  psd:
    method: welch          # or "periodogram" (whole record)
    segments: 4            # Welch: record / segments per FFT, half overlap (7 averages)
    bins_per_decade: 10    # PSD ordinates averaged in log-spaced bins
    confidence: 0.95       # each bin's upper chi-square limit (a bin of the lowest octave holds 2-4 dof); 0: the estimates
  allan:
    min_clusters: 9        # largest averaging time leaves at least this many clusters
  bound:
    tau_grid: {min_s: 0.1, max_s: 100000, n: 50}   # tau_G scanned, one linear program each
    max_lines: 3           # narrow lines tried as terms of their own, kept where they lower the predicted variance; 0: Eq. 26
    line_tolerance: 0.25   # a line may move by this share of its frequency in a new unit (the recordings' spread widens it)
    coverage: 0.95         # probability a new recording lies below the bound (leave one recording out)
    confidence: 0.95       # of that statement for the recordings fitted (four support 0.47 at 0.95)
    coverage_strict: false
    lift: spread           # the lift per frequency follows the recordings' spread there; uniform: the same dB everywhere
    margin_db: 0
