# tropobound's default configuration. Generated from src/tropobound/config_types.py (python -m
# tropobound.config_types --write): edit that file, not this one. config/README.md describes every key.

residuals: ""  # residual netCDF file
variable: "residual"  # name of the residual variable in that file
ztd:  # measured zenith total delays: residuals ZTD - model for each of `models`, one bound per model
  files: []  # glob patterns
  stations_csv: ""  # station, lat_deg, lon_deg, height_m (ellipsoidal)
  models: ["mops", "gpt2w"]  # mops | gpt2w | saastamoinen_met
  gpt2w_grid: ""  # a gpt2_5w.grd file (needed for gpt2w; gives mops its geoid)
  pressure_range_hpa: {}  # per station [min, max]: barometer readings outside are errors
  barometer_faults: {}  # per station [[start, end], ...]: known faulty barometer
  outlier_k: 6  # ZTD outliers: > k robust sd from a 1-day running median
  plausible_m: [1.0, 3.0]  # ZTD outside this range (m) is rejected per epoch, counted as 'implausible'
  group_mb: 500  # text (MB) read per parsing job; the files are cut into jobs of this much
synthetic:  # the synthetic default fleet, used when `residuals` and `ztd.files` are empty
  seed: 2018  # seed of the synthetic fleet (the data are a pure function of the `synthetic` keys)
  n_stations: 100  # stations of the synthetic fleet
  year: 2018  # calendar year of its epochs
  sample_interval_s: 300  # its sample interval
  days: null  # null: the whole year
window:  # the Langel window of the ACF (Eq. 11-12)
  T1_s: 64800  # 18 h: mission duration (longest commercial flight, paper Section 4.3)
  T2_s: 129600  # 36 h = 2 T1: end of the taper (ratio of the paper's Figure 2)
psd:  # the PSD estimates of each segment (Eq. 13) and the PSD jobs
  estimator: "prewhitened"  # or 'direct' (plain Eq. 13 on the gapped sample ACF)
  pad_factor: 4  # zero padding of the windowed ACF: the frequency grid has spacing 1/(2 T2 pad_factor)
  confidence: 0  # 0: the envelope of the Eq. 13 estimates (the paper's); p: of their upper p limits (a priced extra step)
  batch_size: "auto"  # stations per PSD job: auto (about n/16 within 50..256, / years) or a number
  threads: 1  # Dask threads per PSD job
segmentation:  # the split of each record into quasi-stationary segments (Section 5.1)
  method: "changepoint"  # or 'none': the whole record is one segment
  block_s: 21600  # 6 h sub-windows of the variance change-point search
  min_corr_times: 10  # a segment spans >= 10 correlation times (Section 5.1.1)
  min_length_T2: 4  # ... and >= 4 T2
classification:  # each segment's class: WSS, slowly varying, unstable, fault (Appendix A)
  fault_block_s: 21600  # 6 h block means for the mean-step (fault) search
  fault_min_step_m: 0.05  # smallest mean step called a fault
  fault_k_sigma: 5  # ... and its significance under the station's correlated noise
  fault_method: "changepoint"  # changepoint | glr (matched filter: more power, but cuts real weather; see README)
  fault_glr_block_s: 3600  # glr: 1 h block means
  fault_glr_threshold: 6  # glr: threshold on |z| (1 false fault per 100 synthetic station-years)
  fault_edge_k_sigma: 0  # glr: each edge alone, in the step's direction (0: edges agree in sign)
  fault_max_duration_s: 2592000  # 30 d: longer shifts are regimes, not transients
  wss_trend_t: 3  # variance-trend t-statistic above which a segment is not wss
  eq3_max_ratio: 0.1  # Eq. 3: tau |d ln R/dt| below this is 'slow', above it a fault
  unstable_cost_ratio: 0.3  # power law fits the PSD 3x better than a FOGM: unstable (1/f^n)
validation:  # the checks of the residuals before any fit
  min_valid_factor: 10  # a station needs >= factor * T2/dt valid samples
  max_abs_m: 3.0  # a residual beyond this (m) is an error: larger than a whole zenith delay
  max_robust_sd_m: 0.5  # a station whose robust sd exceeds this (m) is an error (units?)
  min_robust_sd_m: 0.003  # ... below this (3 mm) an error too: metres labelled as cm or mm?
verify:  # the Kalman check of the fitted bound (Eq. 4-5, 10, 23)
  allow_violation: false  # true: a broken Kalman check is reported but the run exits 0
bound:  # the model bounding the fleet's envelope (Eq. 19) and its calibrated coverage
  model: "fogm"  # fogm (the paper's) | fogm_white (FOGM + white noise, the white part in R)
  tau_criterion: "min_sigma"  # min_sigma | min_log_excess | min_predicted_variance (by bound.filter) | fixed
  tau_s: null  # the tau for 'fixed'
  tau_grid:  # the log-spaced correlation times scanned for the FOGM frontier
    min_s: 600  # the log-spaced grid of correlation times written to `frontier.csv`
    max_s: 1000000  # the log-spaced grid of correlation times written to `frontier.csv`
    n: 200  # the log-spaced grid of correlation times written to `frontier.csv`
  coverage: 0.95  # the probability that a new station of the same population (or a new year of one of the fleet's stations, when years are held out) has a true PSD below the bound at every frequency of the fit, held with bound.confidence (e.g. 0.95, 0.9999; null: the paper's bound)
  coverage_strict: false  # true: a level the stations cannot support is an error, not a warning (from 0.99 always)
  confidence: 0.95  # of the statement, for these stations (a tolerance limit: 95/95 by default)
  tail:  # the tail beyond the order statistics
    per_sqrt_n: 2.5  # the tail is the `per_sqrt_n sqrt(n)` largest of n scores, at most a quarter of them
    min_exceedances: 15  # at least this many above the threshold: a tail fit takes `min_exceedances / 0.25` units
    max_shape: 0.0  # GPD shape bound of the scores in dB: 0, no heavier than exponential (a power-law PSD tail)
  margin_db: 0  # a fixed margin (dB) on top, its price in sigma stated in the model record
  groups: null  # one bound per group besides the global one (model/groups.json): stations by latitude band, Koeppen-Geiger climate class or a station coordinate of the residual file, or segments by season
  filter:  # the user's filter, for tau_criterion min_predicted_variance (the worked example)
    interval_s: null  # measurement interval, s (null: the data's)
    sigma_range_m: 0.05  # white ranging noise sd, m
    mission_s: 64800  # the variance is predicted at the end of this mission (s)
coverage:  # the calibration's units (model/coverage*.csv, coverage.json)
  by_year: true  # station-years instead of stations when the record spans two record years
export:  # the exports: kalibr, VINS-Fusion, RTKLIB and JSON forms of the bound, each Kalman-checked
  dt_s: [1.0, 30.0]  # intervals (s) of the FOGM's discrete (phi, q) in the tropospheric export (and the data's)
  imu_horizon_s: 10.0  # the IMU pair's criterion: the least drift of the integrated error over this outage, s
  imu_fix_s: 1.0  # the strapdown check's fix: sd of sqrt(white level x this), s
monitor:  # `tropobound monitor MODEL` / `snakemake monitor`: new data against a deployed bound
  model: null  # a deployed fleet_model.json, copied out of results/ (never rewritten)
  confidence: 0.99  # family-wise per station: a station that follows the model alarms with probability <= 0.01
report:  # the HTML and PDF reports
  closest_stations: 24  # per-station pages for the stations closest to the bound (plus every fault / unstable one)
  per_page: 8  # stations per page
dask:  # where the Dask tasks of the PSD and Kalman-check jobs run
  scheduler: "threads"  # where the PSD and Kalman-check tasks run: threads in each job, or tcp://host:port
cache:  # content-addressed results downstream of the fit (see config/README.md)
  enabled: true  # cache each station's segments (the change-point search), each segment's Eq
  dir: "results/cache"  # where (relative to the working directory)
  max_mb: 2000  # least recently used entries are dropped beyond this
imu:  # static IMU recordings -> white + FOGM + random-walk bound (`snakemake imu`)
  recordings: []  # glob patterns of .nc / .csv / .rda / .mat recordings; empty: the synthetic default
  variable: "imu"  # netCDF variable (time, channel)
  channel_units: {}  # CSV/.rda: channel name (or gyro / accel) -> unit, where the file has none
  datasheet: ""  # row of the package's datasheet table to compare with; '' for none
  mat:  # how a MATLAB (.mat) recording's variables are read
    variables: {}  # MATLAB variable -> its unit (an N x 3 x-y-z triad or an N-vector per variable)
    rate_hz: null  # the sample rate, Hz; null: read from the file
  in_report: false  # true: results/report/report.pdf gains the IMU section (and runs it)
  threads: 2  # Dask threads per recording (channels in parallel)
  limits:  # a static recording beyond these (SI) is refused: wrong units?
    max_gyro_rad_s: 35  # 2000 deg/s, the largest common full scale
    max_accel_m_s2: 200  # about 20 g
    max_interval_s: 1.0  # IMUs run at 1 Hz or faster: a longer interval is refused (ms labelled s?)
    gravity_range: [0.5, 2.0]  # a static accelerometer triad's mean norm, in g (m/s2 labelled g reads 9.8)
  synthetic:  # the synthetic default recordings, used when `imu.recordings` is empty
    seed: 2026  # the synthetic default: STIM300-like white + flicker + random walk per channel with a turn-on bias
    n_recordings: 5  # how many recordings are simulated
    hours: 2.0  # the paper's runs are 10 h; 2 h keeps the demo quick
    rate_hz: 125  # their sample rate, Hz (the STIM300's 125 Hz)
  psd:  # the recordings' PSD estimates
    method: "welch"  # or 'periodogram' (whole record)
    segments: 4  # Welch: record / segments per FFT, half overlap (7 averages)
    bins_per_decade: 10  # PSD ordinates averaged in log-spaced bins
    confidence: 0.95  # each bin's upper chi-square limit (a bin of the lowest octave holds 2-4 dof); 0: the estimates
  allan:  # the recordings' Allan deviations
    min_clusters: 9  # largest averaging time leaves at least this many clusters
  bound:  # the white + FOGM + random walk (+ lines) bound of each channel (Eq. 26)
    tau_grid:  # tau_G scanned, one linear program each
      min_s: 0.1  # the log-spaced tau_G of the scan
      max_s: 100000  # the log-spaced tau_G of the scan
      n: 50  # the log-spaced tau_G of the scan
    max_lines: 3  # narrow lines tried as terms of their own, kept where they lower the predicted variance; 0: Eq. 26
    line_tolerance: 0.25  # a line may move by this share of its frequency in a new unit (the recordings' spread widens it)
    coverage: 0.95  # probability a new recording lies below the bound (leave one recording out)
    coverage_strict: false  # as `bound.coverage`, per channel, the units being the recordings (`results/imu/coverage.csv`, `model.json`)
    confidence: 0.95  # of that statement for the recordings fitted (four support 0.47 at 0.95)
    lift: "spread"  # the lift per frequency follows the recordings' spread there; uniform: the same dB everywhere
    margin_db: 0  # as `bound.coverage`, per channel, the units being the recordings (`results/imu/coverage.csv`, `model.json`)
