$schema: "https://json-schema.org/draft/2020-12/schema"
description: tropobound workflow configuration
type: object
properties:
  residuals:
    type: string
    default: ""
    description: residual netCDF file; empty for the synthetic default fleet
  variable:
    type: string
    default: residual
  ztd:
    type: object
    default: {}
    properties:
      files: {type: array, items: {type: string}, default: []}
      stations_csv: {type: string, default: ""}
      models:
        type: array
        items: {type: string, enum: [mops, gpt2w, saastamoinen_met]}
        minItems: 1
        default: [mops, gpt2w]
      gpt2w_grid: {type: string, default: ""}
      pressure_range_hpa:
        type: object
        default: {}
        additionalProperties: {type: array, items: {type: number}, minItems: 2, maxItems: 2}
      barometer_faults:
        type: object
        default: {}
        additionalProperties:
          type: array
          items: {type: array, items: {type: string}, minItems: 2, maxItems: 2}
      outlier_k: {type: number, exclusiveMinimum: 0, default: 6}
      plausible_m:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 2
        maxItems: 2
        default: [1.0, 3.0]
      group_mb:
        description: >-
          text read per parsing job (MB; compressed files count at 8x their size): the files are cut into
          jobs of this much, SuomiNet and NGL files by station, SINEX and Bernese files in their sorted order
        type: number
        exclusiveMinimum: 0
        default: 500
    additionalProperties: false
  synthetic:
    type: object
    default: {}
    properties:
      seed: {type: integer, default: 2018}
      n_stations: {type: integer, minimum: 1, default: 100}
      year: {type: integer, minimum: 1980, maximum: 2100, default: 2018}
      sample_interval_s: {type: number, exclusiveMinimum: 0, default: 300}
      days: {type: ["number", "null"], exclusiveMinimum: 0, default: null}
    additionalProperties: false
  window:
    type: object
    default: {}
    properties:
      T1_s: {type: number, exclusiveMinimum: 0, default: 64800}
      T2_s: {type: number, exclusiveMinimum: 0, default: 129600}
    additionalProperties: false
  psd:
    type: object
    default: {}
    properties:
      estimator: {type: string, enum: [prewhitened, direct], default: prewhitened}
      pad_factor: {type: integer, minimum: 1, maximum: 64, default: 4}
      confidence:
        description: >-
          0 (the default, the paper's): the envelope of the segments' Eq. 13 estimates; p: of their upper p
          confidence limits, a conservative step whose price in sigma the model record states
        type: number
        minimum: 0
        exclusiveMaximum: 1
        default: 0
      batch_size:
        default: auto
        oneOf:
          - {type: integer, minimum: 1}
          - {type: string, enum: [auto]}
      threads: {type: integer, minimum: 1, default: 1}
    additionalProperties: false
  segmentation:
    type: object
    default: {}
    properties:
      method: {type: string, enum: [changepoint, none], default: changepoint}
      block_s: {type: number, exclusiveMinimum: 0, default: 21600}
      min_corr_times: {type: number, minimum: 1, default: 10}
      min_length_T2: {type: number, minimum: 1, default: 4}
    additionalProperties: false
  classification:
    type: object
    default: {}
    properties:
      fault_block_s: {type: number, exclusiveMinimum: 0, default: 21600}
      fault_min_step_m: {type: number, exclusiveMinimum: 0, default: 0.05}
      fault_k_sigma: {type: number, exclusiveMinimum: 0, default: 5}
      fault_method: {type: string, enum: [changepoint, glr], default: changepoint}
      fault_glr_block_s: {type: number, exclusiveMinimum: 0, default: 3600}
      fault_glr_threshold: {type: number, exclusiveMinimum: 0, default: 6}
      fault_edge_k_sigma: {type: number, minimum: 0, default: 0}
      fault_max_duration_s: {type: number, exclusiveMinimum: 0, default: 2592000}
      wss_trend_t: {type: number, exclusiveMinimum: 0, default: 3}
      eq3_max_ratio: {type: number, exclusiveMinimum: 0, default: 0.1}
      unstable_cost_ratio: {type: number, exclusiveMinimum: 0, default: 0.3}
    additionalProperties: false
  validation:
    type: object
    default: {}
    properties:
      min_valid_factor: {type: number, minimum: 1, default: 10}
      max_abs_m: {type: number, exclusiveMinimum: 0, default: 3.0}
      max_robust_sd_m: {type: number, exclusiveMinimum: 0, default: 0.5}
      min_robust_sd_m: {type: number, minimum: 0, default: 0.003}
    additionalProperties: false
  verify:
    type: object
    default: {}
    properties:
      allow_violation: {type: boolean, default: false}
    additionalProperties: false
  bound:
    type: object
    default: {}
    properties:
      model: {type: string, enum: [fogm, fogm_white, fogm_white_rw], default: fogm}
      tau_criterion:
        description: >-
          how the frontier point is chosen: min_sigma (the smallest sigma), min_log_excess (closest in shape),
          min_predicted_variance (the smallest tropospheric variance the bound.filter predicts at its mission end),
          fixed (tau_s)
        type: string
        enum: [min_sigma, min_log_excess, min_predicted_variance, fixed]
        default: min_sigma
      tau_s: {type: ["number", "null"], exclusiveMinimum: 0, default: null}
      tau_grid:
        type: object
        default: {}
        properties:
          min_s: {type: number, exclusiveMinimum: 0, default: 600}
          max_s: {type: number, exclusiveMinimum: 0, default: 1000000}
          n: {type: integer, minimum: 3, default: 200}
        additionalProperties: false
      coverage:
        description: >-
          the probability that a new station of the same population (or a new year of one of the fleet's
          stations, when years are held out) has a true PSD below the bound at every frequency of the fit, held
          with bound.confidence (order statistics of the held-out units' noise-corrected scores, or their
          generalized Pareto tail beyond them, e.g. 0.9999); the paper's bound is the floor; null: the paper's
          bound, uncalibrated
        type: ["number", "null"]
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.95
      coverage_strict:
        description: >-
          true: a coverage that the units held out cannot support at bound.confidence is an error, not a warning
          (from 0.99 it is always an error)
        type: boolean
        default: false
      confidence:
        description: >-
          the confidence of the coverage statement for the units fitted (a tolerance limit: the probability, over
          the draw of the fleet, that a new unit's true PSD lies under the bound with at least the stated coverage)
        type: number
        exclusiveMinimum: 0.5
        exclusiveMaximum: 1
        default: 0.95
      tail:
        description: >-
          the generalized Pareto tail of the corrected scores taken for levels the order statistics cannot reach
        type: object
        default: {}
        properties:
          per_sqrt_n: {type: number, exclusiveMinimum: 0, default: 2.5, description: "the tail is the per_sqrt_n sqrt(n) largest of n scores (at most a quarter of them)"}
          min_exceedances: {type: integer, minimum: 10, default: 15, description: "the fewest units above the threshold (a tail fit needs four times as many units)"}
          max_shape: {type: number, minimum: -0.5, maximum: 0.5, default: 0.0, description: "upper bound of the GPD shape of the scores in dB (0: no heavier than exponential, a power-law PSD tail)"}
        additionalProperties: false
      margin_db:
        description: a fixed margin (dB >= 0) stacked on the calibrated bound; its price in sigma is stated
        type: number
        minimum: 0
        default: 0
      groups:
        description: >-
          one bound per group besides the global one (model/groups.json): stations by latitude band, Koeppen-Geiger
          climate class or a station coordinate of the residual file, or segments by season; null: none
        type: ["object", "null"]
        default: null
        properties:
          by: {type: string, enum: [latitude, climate, column, season]}
          edges:
            description: latitude band edges (degrees, increasing), for by latitude
            type: array
            items: {type: number, minimum: -90, maximum: 90}
            minItems: 2
          column: {type: string, minLength: 1, description: "a station coordinate of the residual file, for by column"}
          seasons:
            description: season name -> months (1-12), for by season (default DJF, MAM, JJA, SON)
            type: object
            minProperties: 1
            additionalProperties: {type: array, items: {type: integer, minimum: 1, maximum: 12}, minItems: 1}
        required: [by]
        additionalProperties: false
      filter:
        description: the user's filter, for tau_criterion min_predicted_variance (the worked example's receiver)
        type: object
        default: {}
        properties:
          interval_s: {type: ["number", "null"], exclusiveMinimum: 0, default: null, description: "measurement interval, s (null: the data's)"}
          sigma_range_m: {type: number, exclusiveMinimum: 0, default: 0.05, description: "white ranging noise sd, m"}
          mission_s: {type: number, exclusiveMinimum: 0, default: 64800, description: "mission duration, s (18 h: the default T1)"}
        additionalProperties: false
    additionalProperties: false
  coverage:
    type: object
    default: {}
    properties:
      by_year:
        description: hold out station-years (a new year of a fleet station) instead of stations when the record spans two record years
        type: boolean
        default: true
    additionalProperties: false
  monitor:
    description: the run's data judged against a deployed bound (snakemake monitor); the model is never refitted
    type: object
    default: {}
    properties:
      model:
        description: a deployed fleet_model.json (not one of this run's results, which the run may rewrite)
        type: ["string", "null"]
        minLength: 1
        default: null
      confidence:
        description: >-
          family-wise per station: a station whose PSD lies at or below the bound raises a false alarm with
          probability at most 1 - confidence
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.99
    additionalProperties: false
  report:
    type: object
    default: {}
    properties:
      closest_stations: {type: integer, minimum: 0, default: 24}
      per_page: {type: integer, minimum: 1, maximum: 16, default: 8}
    additionalProperties: false
  dask:
    type: object
    default: {}
    properties:
      scheduler: {type: string, minLength: 1, default: threads}
    additionalProperties: false
  cache:
    type: object
    default: {}
    properties:
      enabled: {type: boolean, default: true}
      dir: {type: string, minLength: 1, default: results/cache}
      max_mb: {type: number, exclusiveMinimum: 0, default: 2000}
    additionalProperties: false
  imu:
    type: object
    default: {}
    properties:
      recordings: {type: array, items: {type: string}, default: []}
      variable: {type: string, default: imu}
      channel_units: {type: object, additionalProperties: {type: string}, default: {}}
      datasheet: {type: string, default: "STIM300 (10 g accel)"}
      in_report: {type: boolean, default: false}
      threads: {type: integer, minimum: 1, default: 2}
      limits:
        type: object
        default: {}
        properties:
          max_gyro_rad_s: {type: number, exclusiveMinimum: 0, default: 35}
          max_accel_m_s2: {type: number, exclusiveMinimum: 0, default: 200}
          max_interval_s: {type: number, exclusiveMinimum: 0, default: 1.0}
          gravity_range:
            type: array
            items: {type: number, exclusiveMinimum: 0}
            minItems: 2
            maxItems: 2
            default: [0.5, 2.0]
        additionalProperties: false
      synthetic:
        type: object
        default: {}
        properties:
          seed: {type: integer, default: 2026}
          n_recordings: {type: integer, minimum: 1, default: 5}
          hours: {type: number, exclusiveMinimum: 0, default: 2.0}
          rate_hz: {type: number, exclusiveMinimum: 0, default: 125}
        additionalProperties: false
      psd:
        type: object
        default: {}
        properties:
          method: {type: string, enum: [welch, periodogram], default: welch}
          segments: {type: integer, minimum: 1, default: 4}
          bins_per_decade: {type: integer, minimum: 1, default: 10}
          confidence: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.95}
        additionalProperties: false
      allan:
        type: object
        default: {}
        properties:
          min_clusters: {type: integer, minimum: 2, default: 9}
        additionalProperties: false
      bound:
        type: object
        default: {}
        properties:
          tau_grid:
            type: object
            default: {}
            properties:
              min_s: {type: number, exclusiveMinimum: 0, default: 0.1}
              max_s: {type: number, exclusiveMinimum: 0, default: 100000}
              n: {type: integer, minimum: 1, default: 50}
            additionalProperties: false
          max_lines:
            description: >-
              narrow spectral lines tried as terms of their own (a second-order Gauss-Markov process each), the
              most prominent first; a line is kept only where it lowers the bound's predicted variance; 0: Eq. 26
            type: integer
            minimum: 0
            default: 3
          line_tolerance:
            description: >-
              the least relative band a spectral line's frequency may move in (a new unit's line anywhere in
              f0 (1 +- line_tolerance) lies under the bound); the recordings' own spread of each line's peak
              widens it; 0: lines fixed at the frequencies the recordings show
            type: number
            minimum: 0
            maximum: 0.5
            default: 0.25
          coverage:
            description: the probability that a new recording lies below the bound at every bin (leave one recording out, order statistics at imu.bound.confidence); null for none
            type: ["number", "null"]
            exclusiveMinimum: 0
            exclusiveMaximum: 1
            default: 0.95
          coverage_strict: {type: boolean, default: false}
          confidence:
            description: the confidence of the coverage statement for the recordings fitted (as bound.confidence)
            type: number
            exclusiveMinimum: 0.5
            exclusiveMaximum: 1
            default: 0.95
          lift:
            description: >-
              the calibrated lift's shape over frequency: spread (by how much the recordings differ at each
              frequency, from the others' for each held-out one: the lift goes where units differ) or uniform (the
              same dB at every frequency)
            type: string
            enum: [spread, uniform]
            default: spread
          margin_db: {type: number, minimum: 0, default: 0}
        additionalProperties: false
    additionalProperties: false
additionalProperties: false
