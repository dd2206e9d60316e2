# SLURM: `snakemake --profile profiles/slurm --default-resources slurm_account=ACCOUNT slurm_partition=PARTITION`
# (needs the `cluster` extra: pip install -e ".[cluster]"). Every job is submitted with sbatch by
# snakemake-executor-plugin-slurm; each rule's mem_mb and runtime come from the rule (workflow/rules/*.smk, sized
# from the batch). Tested on a one-node SLURM 22.05 with accounting (tests/cluster/test_slurm.py, run by .ci/run).
executor: slurm
jobs: 200                      # jobs queued or running at once
latency-wait: 60               # shared file systems can be slow to show a finished job's outputs
restart-times: 1               # a job that failed (out of memory, cancelled) is submitted again, with twice the memory
max-jobs-per-timespan: "50/1s"
rerun-incomplete: false        # a run interrupted mid-job is reported, not silently redone
printshellcmds: false
# The account: give it on the command line (slurm_account=ACCOUNT above). Left empty, the plugin guesses one with
# sacct, which fails on some sites; a site without accounts takes `slurm-no-account: true` instead.
default-resources:
  slurm_partition: ""          # a partition, or "" for the site's default
  mem_mb: 1500
  runtime: 30
# Threads: the jobs' threads do not follow the submitting host's cores (it often has 1, the node many, and the job
# may ask srun for no more than sbatch gave it): `report`, `report_figures` and `verify_batch` take 1 on a cluster,
# `psd_batch` and `imu_spectra` their config keys (psd.threads, imu.threads). Raise a rule's threads here, e.g.
# set-threads: {report: 8, verify_batch: 4}
# Job status: squeue, which works with or without SLURM's accounting (slurmdbd) and sees a job cancelled by hand
# (scancel) as failed, so it is submitted again. It sees a finished job for MinJobAge (scontrol show config;
# default 300 s), which must be at least 3x the plugin's status-check wait (40 s; the plugin warns otherwise).
# The plugin's sacct (`slurm-status-command: sacct`) needs accounting ("accounting storage is disabled" otherwise)
# and, in plugin 2.8.0, takes a cancelled job ("CANCELLED by UID") for a running one: the run then waits for ever.
slurm-status-command: squeue
# Light jobs stay on the submitting host.
local-cores: 1
