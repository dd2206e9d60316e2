"""Dask for real: a ``dask scheduler`` and two ``dask worker`` processes started as a user starts them (the CLI, on
127.0.0.1), the PSD stage sent to them by ``dask.scheduler: tcp://...``, and a worker killed during a batch."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from tropobound.io.residuals import validate_residuals
from tropobound.segmentation.segment import SegmentParams
from tropobound.stages.spectra import SpectralParams, batch_spectra
from tropobound.synthetic.fleet import generate_fleet

distributed = pytest.importorskip("distributed")

DASK = str(Path(sys.executable).with_name("dask"))
PARAMS = SpectralParams(6 * 3600.0, 12 * 3600.0, segmentation=SegmentParams())


def _wait(what: str, ok, seconds: float = 60.0) -> None:
    end = time.monotonic() + seconds
    while not ok():
        if time.monotonic() > end:
            raise TimeoutError(f"{what} did not come up within {seconds:g} s")
        time.sleep(0.2)


def _worker(address: str, name: str, log: Path) -> subprocess.Popen:
    cmd = [DASK, "worker", address, "--name", name, "--nworkers", "1", "--nthreads", "1", "--no-dashboard"]
    cmd += ["--host", "127.0.0.1"]
    return subprocess.Popen(cmd, stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True)


def _stop(proc: subprocess.Popen) -> None:
    """Stop a process this module started, by its pid (its session: a worker's nanny and its child)."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.fixture
def dask_cluster(tmp_path):
    """A scheduler and two workers as separate processes; yields the scheduler's address and the workers."""
    file = tmp_path / "scheduler.json"
    cmd = [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(file)]
    scheduler = subprocess.Popen(
        cmd, stdout=(tmp_path / "scheduler.log").open("w"), stderr=subprocess.STDOUT, start_new_session=True
    )
    workers = []
    try:
        _wait("the dask scheduler", file.exists)
        address = json.loads(file.read_text())["address"]
        workers = [_worker(address, f"w{i}", tmp_path / f"worker{i}.log") for i in range(2)]
        with distributed.Client(address, timeout=30) as client:
            _wait("two dask workers", lambda: len(client.scheduler_info()["workers"]) == 2)
        yield address, workers
    finally:
        for p in [*workers, scheduler]:
            _stop(p)


def _fleet(n_stations: int, days: float):
    ds, _ = generate_fleet(seed=9, n_stations=n_stations, days=days, storm_station=None)
    return validate_residuals(ds, "small", min_valid=10)


def _same(local, remote) -> None:
    for a, b in zip(local, remote, strict=True):
        np.testing.assert_array_equal(a["psd"].values, b["psd"].values)
        assert list(a["category"].values) == list(b["category"].values)


def test_separate_scheduler_and_worker_processes_give_the_threads_results(dask_cluster):
    address, _ = dask_cluster
    ds = _fleet(4, 14)
    local = batch_spectra(ds, PARAMS, threads=2)
    with distributed.Client(address) as client, distributed.get_task_stream(client=client) as stream:
        remote = batch_spectra(ds, PARAMS, threads=2, scheduler=address)
    assert {t["worker"] for t in stream.data} and len(stream.data) >= ds.sizes["station"]
    _same(local, remote)


def test_a_worker_killed_during_a_batch_gives_the_same_results_or_a_clear_error(dask_cluster):
    """The first worker is killed (SIGKILL) once the batch's tasks run: Dask reschedules its tasks on the other
    worker and the batch ends with the threads' results, or it raises; it never returns a partial batch."""
    address, workers = dask_cluster
    ds = _fleet(12, 60)
    local = batch_spectra(ds, PARAMS, threads=2)
    out: dict = {}

    def run():
        try:
            out["remote"] = batch_spectra(ds, PARAMS, threads=2, scheduler=address)
        except Exception as exc:  # noqa: BLE001 (what it raises is what the test reads)
            out["error"] = exc

    thread = threading.Thread(target=run)
    with distributed.Client(address) as client:
        thread.start()
        _wait("the batch's first task", lambda: any(client.processing().values()), 60)
        os.killpg(workers[0].pid, signal.SIGKILL)
        workers[0].wait()
        thread.join(timeout=300)
    assert not thread.is_alive()
    if "error" in out:
        assert "worker" in str(out["error"]).lower() or "Killed" in type(out["error"]).__name__, out["error"]
    else:
        assert len(out["remote"]) == ds.sizes["station"]
        _same(local, out["remote"])
