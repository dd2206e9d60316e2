"""The Dask fan-out: threads by default, or a distributed scheduler whose workers really run the tasks."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from tropobound.config import check_scheduler
from tropobound.io.residuals import validate_residuals
from tropobound.noise.models import FOGM
from tropobound.segmentation.segment import SegmentParams
from tropobound.stages.parallel import fan_out
from tropobound.stages.spectra import SpectralParams, batch_spectra, segments_table
from tropobound.stages.verify import design_filters, segment_checks
from tropobound.synthetic.fleet import generate_fleet

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def cluster():
    with (
        distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl,
        distributed.Client(cl) as client,
    ):
        yield cl, client


def test_scheduler_setting_is_checked():
    assert check_scheduler("threads") == "threads" and check_scheduler(" tcp://10.0.0.1:8786 ") == "tcp://10.0.0.1:8786"
    for bad in ("processes", "10.0.0.1:8786", "file:///etc/passwd", ""):
        with pytest.raises(ValueError, match="dask.scheduler"):
            check_scheduler(bad)


def test_fan_out_keeps_order_on_threads():
    assert fan_out(lambda v: v * 2, range(7), threads=3) == [0, 2, 4, 6, 8, 10, 12]
    assert fan_out(abs, [], threads=2) == []


def test_stages_on_a_local_cluster_run_on_its_workers_and_give_the_same_results(cluster):
    cl, client = cluster
    ds, _ = generate_fleet(seed=9, n_stations=3, days=14, storm_station=None)
    ds = validate_residuals(ds, "small", min_valid=10)
    params = SpectralParams(6 * 3600.0, 12 * 3600.0, segmentation=SegmentParams())
    local = batch_spectra(ds, params, threads=2)
    with distributed.get_task_stream(client=client) as stream:
        remote = batch_spectra(ds, params, threads=2, scheduler=cl.scheduler_address)
    workers = {t["worker"] for t in stream.data}
    # one segmentation task per station and one PSD task per chunk, spread over both workers
    assert len(stream.data) >= ds.sizes["station"] + 1 and len(workers) == 2
    for a, b in zip(local, remote):
        np.testing.assert_array_equal(a["psd"].values, b["psd"].values)
        assert list(a["category"].values) == list(b["category"].values)
    segs = segments_table(local)
    designs = design_filters(FOGM(0.2, 6 * 3600.0), 300.0, ("gnss",))
    rows_local = segment_checks(ds, segs, designs, threads=2)
    with distributed.get_task_stream(client=client) as stream:
        rows_remote = segment_checks(ds, segs, designs, threads=2, scheduler=cl.scheduler_address)
    assert len(stream.data) == int(segs["in_envelope"].sum())  # one drive per segment, on the workers
    pd.testing.assert_frame_equal(rows_local, rows_remote)


def test_threaded_fan_out_does_not_import_distributed():
    """A job on the threaded scheduler never pays for importing distributed (Dask imports it for a scheduler name)."""
    import subprocess
    import sys

    code = (
        "import sys; from tropobound.stages.parallel import fan_out; "
        "assert fan_out(abs, [-1, -2], 1) == [1, 2] and fan_out(abs, [-3, -4], 2) == [3, 4]; "
        "print('distributed' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_an_unreachable_scheduler_is_a_clear_error_naming_the_key(monkeypatch):
    """Issue 30: no scheduler at the address gave a raw OSError traceback after 30 s."""
    import socket

    from tropobound.errors import ConfigError
    from tropobound.stages import parallel

    with socket.socket() as s:  # a port on this machine that nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT_S", 2.0)
    with pytest.raises(ConfigError, match=rf"dask.scheduler: no Dask scheduler answers at tcp://127.0.0.1:{port}"):
        parallel.fan_out(abs, [1, -2], scheduler=f"tcp://127.0.0.1:{port}")
