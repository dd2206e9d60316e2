# SLURM: `snakemake --profile profiles/slurm` (needs the `cluster` extra: pip install -e ".[cluster]").
# Every job is submitted with sbatch by snakemake-executor-plugin-slurm; each rule's threads, mem_mb
# and runtime come from the rule (workflow/rules/*.smk, sized from the batch); set your account and
# partition here or on the command line (--default-resources slurm_account=... slurm_partition=...).
executor: slurm
jobs: 200                      # jobs queued or running at once
latency-wait: 60               # shared file systems can be slow to show a finished job's outputs
restart-times: 1               # a PSD or Kalman-check job that ran out of memory retries with twice the memory
max-jobs-per-timespan: "50/1s"
rerun-incomplete: false        # a run interrupted mid-job is reported, not silently redone
printshellcmds: false
default-resources:
  slurm_account: ""            # your SLURM account (many sites require one)
  slurm_partition: ""          # a partition, or "" for the site's default
  mem_mb: 1500
  runtime: 30
# Light jobs stay on the submitting host.
local-cores: 1
