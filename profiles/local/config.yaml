# One machine: `snakemake --profile profiles/local`. Jobs run side by side up to the cores and memory
# given here; the PSD and Kalman-check batches declare mem_mb, so a large fleet never holds more
# batches in memory at once than `resources` allows.
cores: 2
resources:
  mem_mb: 6000                 # total memory the run may use (MB)
latency-wait: 5
rerun-incomplete: false
