"""The README's SLURM command on a real one-node SLURM with accounting (tests/cluster/slurm.py).

Needs root and Debian's slurm-wlm, slurmdbd, mariadb-server and munge, which ``.ci/run`` installs before it runs
this module (``python3 dev.py test --cluster tests/cluster``); the README's test command leaves it out
(``cluster`` marker, deselected without ``--cluster``).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import time
from pathlib import Path

import pytest
from slurm import ACCOUNT, PARTITION, OneNodeSlurm, missing_programs

from conftest import ROOT, assert_same_results, snakemake_command

pytestmark = pytest.mark.cluster

#: The plugin's first status check this many seconds after a submission (its default, 40 s, is for big clusters).
STATUS_WAIT_S = 2


def readme_slurm_command() -> list[str]:
    """The README's SLURM command (``--profile profiles/slurm --default-resources ...``), with this cluster's
    account and partition for ACCOUNT and PARTITION."""
    text = (ROOT / "README.md").read_text()
    line = re.search(r"^\.venv/bin/snakemake --profile profiles/slurm --default-resources .*$", text, re.M).group(0)
    words = shlex.split(line.split("#")[0])[1:]
    return [w.replace("ACCOUNT", ACCOUNT).replace("PARTITION", PARTITION) for w in words]


def _sacct(cluster: OneNodeSlurm) -> list[dict[str, str]]:
    fields = "JobID,Comment,State,ReqMem,Timelimit,ReqCPUS,AllocCPUS"
    out = cluster.run("sacct", "-a", "-P", "-n", "-S", "now-1hour", "-o", fields)
    return [dict(zip(fields.split(","), row.split("|"))) for row in out.splitlines() if row]


def _planned(workdir: Path, args: list[str]) -> dict[str, dict[str, str]]:
    """Each job's resources as the dry run plans them, by the plugin's comment (``rule_<rule>[_wildcards_...]``)."""
    res = subprocess.run(snakemake_command(workdir, *args, "-n"), capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-3000:]
    planned = {}
    for block in re.split(r"\n(?=(?:local)?rule \w+:)", res.stdout):
        rule = re.match(r"(?:local)?rule (\w+):", block)
        resources = re.search(r"^\s+resources: (.*)$", block, re.M)
        if not (rule and resources) or rule.group(1) == "all":
            continue
        wildcards = re.search(r"^\s+wildcards: (.*)$", block, re.M)
        values = [kv.split("=", 1)[1] for kv in wildcards.group(1).split(", ")] if wildcards else []
        joined = "_".join(values).replace("/", "_")
        key = f"rule_{rule.group(1)}" + (f"_wildcards_{joined}" if joined else "")
        planned[key] = dict(kv.split("=", 1) for kv in resources.group(1).split(", "))
    return planned


def _cancel_a_running_psd_job(cluster: OneNodeSlurm, run: subprocess.Popen, timeout: float = 300) -> str:
    """scancel the first PSD job seen running; its SLURM job id."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and run.poll() is None:
        for row in cluster.run("squeue", "-h", "-o", "%i|%k|%T").splitlines():
            job, comment, state = row.split("|")
            if comment.startswith("rule_psd_batch") and state == "RUNNING":
                cluster.run("scancel", job)
                return job
        time.sleep(0.2)
    raise AssertionError("no PSD job was seen running")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    if os.geteuid() != 0 or missing_programs():
        pytest.fail(f"needs root and {', '.join(missing_programs()) or 'nothing'} (Debian: slurm-wlm slurmdbd "
                    "mariadb-server munge; .ci/run installs them)")  # fmt: skip
    pytest.importorskip("snakemake_executor_plugin_slurm")
    with OneNodeSlurm(tmp_path_factory.mktemp("slurm")) as c:
        yield c


def test_the_readme_slurm_command_gives_the_local_model_and_retries_a_cancelled_job(cluster, tmp_path):
    """The default run through profiles/slurm, as the README writes it: every job an sbatch job of SLURM with
    its rule's mem_mb and runtime (read back from sacct), a PSD job cancelled while it runs is submitted again,
    no job step asks for more CPUs than its job has, and the model, envelope, segments and Kalman check equal a
    local run's, down to the input's SHA-256."""
    local, remote = tmp_path / "local", tmp_path / "slurm"
    local.mkdir(), remote.mkdir()
    res = subprocess.run(snakemake_command(local), capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-3000:]

    args = [*readme_slurm_command(), "--slurm-init-seconds-before-status-checks", str(STATUS_WAIT_S)]
    args[args.index("profiles/slurm")] = str(ROOT / "profiles/slurm")
    planned = _planned(remote, args)
    cmd = snakemake_command(remote, *args)
    del cmd[cmd.index("--cores") : cmd.index("--cores") + 2]  # as the README: the cluster's cores, not this host's
    with open(tmp_path / "slurm.log", "w") as log:
        run = subprocess.Popen(cmd, env=cluster.env(), stdout=log, stderr=subprocess.STDOUT)
        try:
            cancelled = _cancel_a_running_psd_job(cluster, run)
            assert run.wait(timeout=420) == 0, (tmp_path / "slurm.log").read_text()[-4000:]
        finally:
            if run.poll() is None:
                run.kill()

    jobs = _sacct(cluster)
    allocations = {j["JobID"]: j for j in jobs if "." not in j["JobID"]}
    assert allocations[cancelled]["State"].startswith("CANCELLED")
    comment = allocations[cancelled]["Comment"]
    done = [j for j in allocations.values() if j["State"] == "COMPLETED"]
    assert len(done) == len(allocations) - 1, [j for j in allocations.values() if j["State"] != "COMPLETED"]
    assert comment in {j["Comment"] for j in done}, "the cancelled PSD job was not submitted again"
    assert {c.split("_wildcards_")[0] for c in planned} == {j["Comment"].split("_wildcards_")[0] for j in done}
    for job in done:
        want = planned[job["Comment"]]
        attempt = 2 if job["Comment"] == comment else 1
        assert job["ReqMem"] == f"{int(want['mem_mb']) * attempt}M", job
        assert job["Timelimit"] == time.strftime("%H:%M:%S", time.gmtime(60 * int(want["runtime"]) * attempt)), job
    for step in (j for j in jobs if "." in j["JobID"]):
        assert int(step["AllocCPUS"] or 0) <= int(allocations[step["JobID"].split(".")[0]]["AllocCPUS"]), step

    assert_same_results(local / "results", remote / "results")
    models = [json.loads((d / "results/model/fleet_model.json").read_text()) for d in (local, remote)]
    assert models[0]["provenance"]["input_sha256"] == models[1]["provenance"]["input_sha256"]
