# Any batch system through snakemake-executor-plugin-cluster-generic: every job is a job script handed
# to `submit.sh` (here: started as its own background process, as a queue would; replace with sbatch,
# qsub, ...). Used by the test suite to check that a cluster run gives the same results as a local one.
executor: cluster-generic
cluster-generic-submit-cmd: "bash profiles/cluster-generic/submit.sh"
jobs: 4
latency-wait: 10
local-cores: 1
