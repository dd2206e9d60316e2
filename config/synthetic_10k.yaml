# A synthetic fleet at scale: 10,000 stations, one year of 5-min residuals (8 GB, written chunk by
# chunk), e.g. `.venv/bin/snakemake --profile profiles/local --configfile config/synthetic_10k.yaml`.
# About 14 min on 2 cores (README, "On a cluster, and at scale"); set `days` for several years.
synthetic:
  n_stations: 10000
