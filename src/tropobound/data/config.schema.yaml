# Generated from src/tropobound/config_types.py (python -m tropobound.config_types --write): do not edit.
$schema: https://json-schema.org/draft/2020-12/schema
description: The workflow's configuration.
type: object
properties:
  residuals: {description: residual netCDF file, type: string, default: ''}
  variable: {description: name of the residual variable in that file, type: string, default: residual}
  ztd:
    description: 'measured zenith total delays: residuals ZTD - model for each of `models`, one bound per model'
    type: object
    properties:
      files:
        description: glob patterns
        type: array
        default: []
        items: {type: string}
      stations_csv: {description: 'station, lat_deg, lon_deg, height_m (ellipsoidal)', type: string, default: ''}
      models:
        description: mops | gpt2w | saastamoinen_met
        type: array
        default: [mops, gpt2w]
        minItems: 1
        items:
          type: string
          enum: [mops, gpt2w, saastamoinen_met]
      gpt2w_grid: {description: a gpt2_5w.grd file (needed for gpt2w; gives mops its geoid), type: string, default: ''}
      pressure_range_hpa:
        description: 'per station [min, max]: barometer readings outside are errors'
        type: object
        default: {}
        additionalProperties:
          type: array
          minItems: 2
          maxItems: 2
          items: {type: number}
      barometer_faults:
        description: 'per station [[start, end], ...]: known faulty barometer'
        type: object
        default: {}
        additionalProperties:
          type: array
          items:
            type: array
            minItems: 2
            maxItems: 2
            items: {type: string}
      outlier_k: {description: 'ZTD outliers: > k robust sd from a 1-day running median', type: number, default: 6, exclusiveMinimum: 0}
      plausible_m:
        description: ZTD outside this range (m) is rejected per epoch, counted as 'implausible'
        type: array
        default: [1.0, 3.0]
        minItems: 2
        maxItems: 2
        items: {type: number, exclusiveMinimum: 0}
      group_mb: {description: text (MB) read per parsing job; the files are cut into jobs of this much, type: number, default: 500,
        exclusiveMinimum: 0}
    additionalProperties: false
    default: {}
  synthetic:
    description: the synthetic default fleet, used when `residuals` and `ztd.files` are empty
    type: object
    properties:
      seed: {description: seed of the synthetic fleet (the data are a pure function of the `synthetic` keys), type: integer,
        default: 2018}
      n_stations: {description: stations of the synthetic fleet, type: integer, default: 100, minimum: 1}
      year: {description: calendar year of its epochs, type: integer, default: 2018, minimum: 1980, maximum: 2100}
      sample_interval_s: {description: its sample interval, type: number, default: 300, exclusiveMinimum: 0}
      days:
        description: 'null: the whole year'
        type: [number, 'null']
        default: null
        exclusiveMinimum: 0
    additionalProperties: false
    default: {}
  window:
    description: the Langel window of the ACF (Eq. 11-12)
    type: object
    properties:
      T1_s: {description: '18 h: mission duration (longest commercial flight, paper Section 4.3)', type: number, default: 64800,
        exclusiveMinimum: 0}
      T2_s: {description: '36 h = 2 T1: end of the taper (ratio of the paper''s Figure 2)', type: number, default: 129600,
        exclusiveMinimum: 0}
    additionalProperties: false
    default: {}
  psd:
    description: the PSD estimates of each segment (Eq. 13) and the PSD jobs
    type: object
    properties:
      estimator:
        description: or 'direct' (plain Eq. 13 on the gapped sample ACF)
        type: string
        enum: [prewhitened, direct]
        default: prewhitened
      pad_factor: {description: 'zero padding of the windowed ACF: the frequency grid has spacing 1/(2 T2 pad_factor)', type: integer,
        default: 4, minimum: 1, maximum: 64}
      confidence: {description: '0: the envelope of the Eq. 13 estimates (the paper''s); p: of their upper p limits (a priced
          extra step)', type: number, default: 0, minimum: 0, exclusiveMaximum: 1}
      batch_size:
        description: 'stations per PSD job: auto (about n/16 within 50..256, / years) or a number'
        default: auto
        anyOf:
        - {type: integer, exclusiveMinimum: 0}
        - {type: string, const: auto}
      threads: {description: Dask threads per PSD job, type: integer, default: 1, minimum: 1}
    additionalProperties: false
    default: {}
  segmentation:
    description: the split of each record into quasi-stationary segments (Section 5.1)
    type: object
    properties:
      method:
        description: 'or ''none'': the whole record is one segment'
        type: string
        enum: [changepoint, none]
        default: changepoint
      block_s: {description: 6 h sub-windows of the variance change-point search, type: number, default: 21600, exclusiveMinimum: 0}
      min_corr_times: {description: a segment spans >= 10 correlation times (Section 5.1.1), type: number, default: 10, minimum: 1}
      min_length_T2: {description: '... and >= 4 T2', type: number, default: 4, minimum: 1}
    additionalProperties: false
    default: {}
  classification:
    description: 'each segment''s class: WSS, slowly varying, unstable, fault (Appendix A)'
    type: object
    properties:
      fault_block_s: {description: 6 h block means for the mean-step (fault) search, type: number, default: 21600, exclusiveMinimum: 0}
      fault_min_step_m: {description: smallest mean step called a fault, type: number, default: 0.05, exclusiveMinimum: 0}
      fault_k_sigma: {description: '... and its significance under the station''s correlated noise', type: number, default: 5,
        exclusiveMinimum: 0}
      fault_method:
        description: 'changepoint | glr (matched filter: more power, but cuts real weather; see README)'
        type: string
        enum: [changepoint, glr]
        default: changepoint
      fault_glr_block_s: {description: 'glr: 1 h block means', type: number, default: 3600, exclusiveMinimum: 0}
      fault_glr_threshold: {description: 'glr: threshold on |z| (1 false fault per 100 synthetic station-years)', type: number,
        default: 6, exclusiveMinimum: 0}
      fault_edge_k_sigma: {description: 'glr: each edge alone, in the step''s direction (0: edges agree in sign)', type: number,
        default: 0, minimum: 0}
      fault_max_duration_s: {description: '30 d: longer shifts are regimes, not transients', type: number, default: 2592000,
        exclusiveMinimum: 0}
      wss_trend_t: {description: variance-trend t-statistic above which a segment is not wss, type: number, default: 3, exclusiveMinimum: 0}
      eq3_max_ratio: {description: 'Eq. 3: tau |d ln R/dt| below this is ''slow'', above it a fault', type: number, default: 0.1,
        exclusiveMinimum: 0}
      unstable_cost_ratio: {description: 'power law fits the PSD 3x better than a FOGM: unstable (1/f^n)', type: number, default: 0.3,
        exclusiveMinimum: 0}
    additionalProperties: false
    default: {}
  validation:
    description: the checks of the residuals before any fit
    type: object
    properties:
      min_valid_factor: {description: a station needs >= factor * T2/dt valid samples, type: number, default: 10, minimum: 1}
      max_abs_m: {description: 'a residual beyond this (m) is an error: larger than a whole zenith delay', type: number, default: 3.0,
        exclusiveMinimum: 0}
      max_robust_sd_m: {description: 'a station whose robust sd exceeds this (m) is an error (units?)', type: number, default: 0.5,
        exclusiveMinimum: 0}
      min_robust_sd_m: {description: '... below this (3 mm) an error too: metres labelled as cm or mm?', type: number, default: 0.003,
        minimum: 0}
    additionalProperties: false
    default: {}
  verify:
    description: the Kalman check of the fitted bound (Eq. 4-5, 10, 23)
    type: object
    properties:
      allow_violation: {description: 'true: a broken Kalman check is reported but the run exits 0', type: boolean, default: false}
    additionalProperties: false
    default: {}
  bound:
    description: the model bounding the fleet's envelope (Eq. 19) and its calibrated coverage
    type: object
    properties:
      model:
        description: fogm (the paper's) | fogm_white (FOGM + white noise, the white part in R)
        type: string
        enum: [fogm, fogm_white, fogm_white_rw]
        default: fogm
      tau_criterion:
        description: min_sigma | min_log_excess | min_predicted_variance (by bound.filter) | fixed
        type: string
        enum: [min_sigma, min_log_excess, min_predicted_variance, fixed]
        default: min_sigma
      tau_s:
        description: the tau for 'fixed'
        type: [number, 'null']
        default: null
        exclusiveMinimum: 0
      tau_grid:
        description: the log-spaced correlation times scanned for the FOGM frontier
        type: object
        properties:
          min_s: {description: the log-spaced grid of correlation times written to `frontier.csv`, type: number, default: 600,
            exclusiveMinimum: 0}
          max_s: {description: the log-spaced grid of correlation times written to `frontier.csv`, type: number, default: 1000000,
            exclusiveMinimum: 0}
          n: {description: the log-spaced grid of correlation times written to `frontier.csv`, type: integer, default: 200,
            minimum: 3}
        additionalProperties: false
        default: {}
      coverage:
        description: the probability that a new station of the same population (or a new year of one of the fleet's stations,
          when years are held out) has a true PSD below the bound at every frequency of the fit, held with bound.confidence
          (order statistics of the held-out units' noise-corrected scores, or their generalized Pareto tail beyond them, e.g.
          0.9999)
        type: [number, 'null']
        default: 0.95
        exclusiveMinimum: 0
        exclusiveMaximum: 1
      coverage_strict: {description: 'true: a level the stations cannot support is an error, not a warning (from 0.99 always)',
        type: boolean, default: false}
      confidence: {description: 'of the statement, for these stations (a tolerance limit: 95/95 by default)', type: number,
        default: 0.95, exclusiveMinimum: 0.5, exclusiveMaximum: 1}
      tail:
        description: the tail beyond the order statistics
        type: object
        properties:
          per_sqrt_n: {description: 'the tail is the 2.5 sqrt(n) largest scores of n (25 of 100), at most a quarter of them',
            type: number, default: 2.5, exclusiveMinimum: 0}
          min_exceedances: {description: at least this many above the threshold (a tail fit needs four times as many stations),
            type: integer, default: 15, minimum: 10}
          max_shape: {description: 'GPD shape bound of the scores in dB: 0, no heavier than exponential (a power-law PSD tail)',
            type: number, default: 0.0, minimum: -0.5, maximum: 0.5}
        additionalProperties: false
        default: {}
      margin_db: {description: 'a fixed margin (dB) on top, its price in sigma stated in the model record', type: number,
        default: 0, minimum: 0}
      groups:
        description: 'one bound per group besides the global one (model/groups.json): stations by latitude band, Koeppen-Geiger
          climate class or a station coordinate of the residual file, or segments by season'
        type: [object, 'null']
        default: null
        required: [by]
        properties:
          by:
            description: what the groups are
            type: string
            enum: [latitude, climate, column, season]
          edges:
            description: latitude band edges (degrees, increasing), for by latitude
            type: array
            minItems: 2
            items: {type: number, minimum: -90, maximum: 90}
          column:
            description: a station coordinate of the residual file, for by column
            type: [string, 'null']
            minLength: 1
          seasons:
            description: season name -> months (1-12), for by season (the meteorological seasons)
            type: object
            minProperties: 1
            additionalProperties:
              type: array
              minItems: 1
              items: {type: integer, minimum: 1, maximum: 12}
        additionalProperties: false
      filter:
        description: the user's filter, for tau_criterion min_predicted_variance (the worked example)
        type: object
        properties:
          interval_s:
            description: 'measurement interval, s (null: the data''s)'
            type: [number, 'null']
            default: null
            exclusiveMinimum: 0
          sigma_range_m: {description: 'white ranging noise sd, m', type: number, default: 0.05, exclusiveMinimum: 0}
          mission_s: {description: the variance is predicted at the end of this mission (s), type: number, default: 64800,
            exclusiveMinimum: 0}
        additionalProperties: false
        default: {}
    additionalProperties: false
    default: {}
  coverage:
    description: the calibration's units (model/coverage*.csv, coverage.json)
    type: object
    properties:
      by_year: {description: station-years instead of stations when the record spans two record years, type: boolean, default: true}
    additionalProperties: false
    default: {}
  export:
    description: 'the exports: kalibr, VINS-Fusion, RTKLIB and JSON forms of the bound, each Kalman-checked'
    type: object
    properties:
      dt_s:
        description: intervals (s) of the FOGM's discrete (phi, q) in the tropospheric export (and the data's)
        type: array
        default: [1.0, 30.0]
        items: {type: number, exclusiveMinimum: 0}
      imu_horizon_s: {description: 'the IMU pair''s criterion: the least drift of the integrated error over this outage, s',
        type: number, default: 10.0, exclusiveMinimum: 0}
      imu_fix_s: {description: 'the strapdown check''s fix: sd of sqrt(white level x this), s', type: number, default: 1.0,
        exclusiveMinimum: 0}
    additionalProperties: false
    default: {}
  monitor:
    description: '`tropobound monitor MODEL` / `snakemake monitor`: new data against a deployed bound'
    type: object
    properties:
      model:
        description: a deployed fleet_model.json, copied out of results/ (never rewritten)
        type: [string, 'null']
        default: null
        minLength: 1
      confidence: {description: 'family-wise per station: a station that follows the model alarms with probability <= 0.01',
        type: number, default: 0.99, exclusiveMinimum: 0, exclusiveMaximum: 1}
    additionalProperties: false
    default: {}
  report:
    description: the HTML and PDF reports
    type: object
    properties:
      closest_stations: {description: per-station pages for the stations closest to the bound (plus every fault / unstable
          one), type: integer, default: 24, minimum: 0}
      per_page: {description: stations per page, type: integer, default: 8, minimum: 1, maximum: 16}
    additionalProperties: false
    default: {}
  dask:
    description: where the Dask tasks of the PSD and Kalman-check jobs run
    type: object
    properties:
      scheduler: {description: 'where the PSD and Kalman-check tasks run: threads in each job, or tcp://host:port', type: string,
        default: threads, minLength: 1}
    additionalProperties: false
    default: {}
  cache:
    description: content-addressed results downstream of the fit (see config/README.md)
    type: object
    properties:
      enabled: {description: 'cache each station''s segments (the change-point search), each segment''s Eq', type: boolean,
        default: true}
      dir: {description: where (relative to the working directory), type: string, default: results/cache, minLength: 1}
      max_mb: {description: least recently used entries are dropped beyond this, type: number, default: 2000, exclusiveMinimum: 0}
    additionalProperties: false
    default: {}
  imu:
    description: static IMU recordings -> white + FOGM + random-walk bound (`snakemake imu`)
    type: object
    properties:
      recordings:
        description: 'glob patterns of .nc / .csv / .rda recordings; empty: the synthetic default'
        type: array
        default: []
        items: {type: string}
      variable: {description: 'netCDF variable (time, channel)', type: string, default: imu}
      channel_units:
        description: 'CSV/.rda: channel name (or gyro / accel) -> unit, where the file has none'
        type: object
        default: {}
        additionalProperties: {type: string}
      datasheet: {description: row of the package's datasheet table drawn in black; '' for none, type: string, default: STIM300
          (10 g accel)}
      in_report: {description: 'true: results/report/report.pdf gains the IMU section (and runs it)', type: boolean, default: false}
      threads: {description: Dask threads per recording (channels in parallel), type: integer, default: 2, minimum: 1}
      limits:
        description: 'a static recording beyond these (SI) is refused: wrong units?'
        type: object
        properties:
          max_gyro_rad_s: {description: '2000 deg/s, the largest common full scale', type: number, default: 35, exclusiveMinimum: 0}
          max_accel_m_s2: {description: about 20 g, type: number, default: 200, exclusiveMinimum: 0}
          max_interval_s: {description: 'IMUs run at 1 Hz or faster: a longer interval is refused (ms labelled s?)', type: number,
            default: 1.0, exclusiveMinimum: 0}
          gravity_range:
            description: a static accelerometer triad's mean norm, in g (m/s2 labelled g reads 9.8)
            type: array
            default: [0.5, 2.0]
            minItems: 2
            maxItems: 2
            items: {type: number, exclusiveMinimum: 0}
        additionalProperties: false
        default: {}
      synthetic:
        description: the synthetic default recordings, used when `imu.recordings` is empty
        type: object
        properties:
          seed: {description: 'the synthetic default: STIM300-like white + flicker + random walk per channel with a turn-on
              bias', type: integer, default: 2026}
          n_recordings: {description: 'the synthetic default: STIM300-like white + flicker + random walk per channel with
              a turn-on bias', type: integer, default: 5, minimum: 1}
          hours: {description: the paper's runs are 10 h; 2 h keeps the demo quick, type: number, default: 2.0, exclusiveMinimum: 0}
          rate_hz: {description: 'the synthetic default: STIM300-like white + flicker + random walk per channel with a turn-on
              bias', type: number, default: 125, exclusiveMinimum: 0}
        additionalProperties: false
        default: {}
      psd:
        description: the recordings' PSD estimates
        type: object
        properties:
          method:
            description: or 'periodogram' (whole record)
            type: string
            enum: [welch, periodogram]
            default: welch
          segments: {description: 'Welch: record / segments per FFT, half overlap (7 averages)', type: integer, default: 4,
            minimum: 1}
          bins_per_decade: {description: PSD ordinates averaged in log-spaced bins, type: integer, default: 10, minimum: 1}
          confidence: {description: 'each bin''s upper chi-square limit (a bin of the lowest octave holds 2-4 dof); 0: the
              estimates', type: number, default: 0.95, minimum: 0, exclusiveMaximum: 1}
        additionalProperties: false
        default: {}
      allan:
        description: the recordings' Allan deviations
        type: object
        properties:
          min_clusters: {description: largest averaging time leaves at least this many clusters, type: integer, default: 9,
            minimum: 2}
        additionalProperties: false
        default: {}
      bound:
        description: the white + FOGM + random walk (+ lines) bound of each channel (Eq. 26)
        type: object
        properties:
          tau_grid:
            description: tau_G scanned, one linear program each
            type: object
            properties:
              min_s: {description: the log-spaced tau_G of the scan, type: number, default: 0.1, exclusiveMinimum: 0}
              max_s: {description: the log-spaced tau_G of the scan, type: number, default: 100000, exclusiveMinimum: 0}
              n: {description: the log-spaced tau_G of the scan, type: integer, default: 50, minimum: 1}
            additionalProperties: false
            default: {}
          max_lines: {description: 'narrow lines tried as terms of their own, kept where they lower the predicted variance;
              0: Eq. 26', type: integer, default: 3, minimum: 0}
          line_tolerance: {description: a line may move by this share of its frequency in a new unit (the recordings' spread
              widens it), type: number, default: 0.25, minimum: 0, maximum: 0.5}
          coverage:
            description: probability a new recording lies below the bound (leave one recording out)
            type: [number, 'null']
            default: 0.95
            exclusiveMinimum: 0
            exclusiveMaximum: 1
          coverage_strict: {description: 'as `bound.coverage`, per channel, the units being the recordings (`results/imu/coverage.csv`,
              `model.json`)', type: boolean, default: false}
          confidence: {description: of that statement for the recordings fitted (four support 0.47 at 0.95), type: number,
            default: 0.95, exclusiveMinimum: 0.5, exclusiveMaximum: 1}
          lift:
            description: 'the lift per frequency follows the recordings'' spread there; uniform: the same dB everywhere'
            type: string
            enum: [spread, uniform]
            default: spread
          margin_db: {description: 'as `bound.coverage`, per channel, the units being the recordings (`results/imu/coverage.csv`,
              `model.json`)', type: number, default: 0, minimum: 0}
        additionalProperties: false
        default: {}
    additionalProperties: false
    default: {}
additionalProperties: false
