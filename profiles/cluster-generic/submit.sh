#!/usr/bin/env bash
# Submit one Snakemake job script: run it as its own background process and print its id.
# A real queue replaces this line with e.g. `sbatch --parsable "$1"`.
set -euo pipefail
jobscript="$1"
mkdir -p logs/cluster
nohup bash "$jobscript" > "logs/cluster/$(basename "$jobscript").out" 2>&1 &
echo $!
