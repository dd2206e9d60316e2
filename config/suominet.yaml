# The real-data example: SuomiNet zenith total delays of the five Arizona stations in 2015,
# residuals against MOPS and GPT2w, one bound per model (results/mops/, results/gpt2w/).
# Run from the project root:  .venv/bin/snakemake --cores 2 --configfile config/suominet.yaml
# The data are the suominet-arizona example data set, fetched by name into the data cache on first
# use (`tropobound data fetch suominet-arizona`; see README, "Example data"). KITT has almost no surface meteorology in the daily files, so the
# met-driven Saastamoinen model is left out here; add `saastamoinen_met` for other years).
ztd:
  files: ["dataset:suominet-arizona/*dy_2015.plt"]
  stations_csv: dataset:suominet-arizona/stations.csv
  models: [mops, gpt2w]
  gpt2w_grid: dataset:gpt-grids/gpt2_5w.grd
  # barometer plausibility cuts and the KITT barometer fault, as published with pwv_kpno
  pressure_range_hpa: {KITT: [775, 1000], AZAM: [880, 925], P014: [870, 1000], SA46: [900, 1000], SA48: [910, 1000]}
  barometer_faults: {KITT: [["2016-01-01", "2016-04-01"]]}
psd:
  batch_size: 5
