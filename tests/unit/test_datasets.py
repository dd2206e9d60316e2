"""Example data sets by name (tropobound.datasets): fetched over HTTP from a local server, checked, refused."""

from __future__ import annotations

import functools
import http.server
import os
import shutil
import subprocess
import sys
import threading

import pytest

from conftest import ROOT, dataset_file, requires_dataset, snakemake_command
from tropobound import datasets
from tropobound.errors import ConfigError, InputError


@pytest.fixture
def mirror(tmp_path):
    """A local HTTP server on 127.0.0.1 serving a mirror laid out as ``URL/NAME/FILE``; its address."""
    root = tmp_path / "mirror"
    root.mkdir()
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(root))
    handler.log_message = lambda *a: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield root, f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


def _publish(root, name: str) -> None:
    """Put data set ``name``'s files (from the filled cache) on the mirror."""
    (root / name).mkdir()
    for file in datasets.DATASETS[name].files:
        shutil.copyfile(dataset_file(name, file), root / name / file)


def _env(cache, url: str) -> dict[str, str]:
    return os.environ | {"TROPOBOUND_DATA": str(cache), "TROPOBOUND_DATA_URL": url}


def _tropobound(*args: str, env) -> subprocess.CompletedProcess:
    code = "import sys; from tropobound.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True, text=True)


@requires_dataset("suominet-arizona")
@requires_dataset("gpt-grids")
@pytest.mark.workflow
def test_fetch_by_name_fills_a_fresh_cache_and_the_suominet_config_runs_from_it(mirror, tmp_path):
    """`tropobound data fetch suominet-arizona` from the server: every file in the cache with its registry SHA-256;
    then config/suominet.yaml, which names the data sets, reads its delays to residuals from that cache (fetching the
    GPT2w grid it names on first use; tests/workflow fits them)."""
    root, url = mirror
    for name in ("suominet-arizona", "gpt-grids"):
        _publish(root, name)
    cache = tmp_path / "cache"
    env = _env(cache, url)
    res = _tropobound("data", "fetch", "suominet-arizona", env=env)
    assert res.returncode == 0, res.stderr
    assert "62 files, checksums verified" in res.stdout
    files = sorted(p.name for p in (cache / "suominet-arizona").iterdir())
    assert files == sorted([*datasets.DATASETS["suominet-arizona"].files, "stations.csv"])
    run = tmp_path / "run"
    run.mkdir()
    cmd = snakemake_command(run, "residuals", "--configfile", str(ROOT / "config/suominet.yaml"))  # read to residuals
    res = subprocess.run(cmd, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-3000:]
    assert list((run / "results/residuals/mops").glob("*.nc")) and list((run / "results/residuals/gpt2w").glob("*.nc"))
    assert (cache / "gpt-grids" / "gpt2_5w.grd").exists()  # named by the config, fetched on first use
    listed = _tropobound("data", "list", env=env).stdout
    assert "suominet-arizona" in listed and "gpt-grids" in listed and "not fetched" in listed  # the IMU set


@requires_dataset("gpt-grids")
def test_a_corrupted_file_is_refused_and_not_kept(mirror, tmp_path):
    """A file on the server whose bytes differ from the registry's SHA-256: a clear error naming it, exit 1, and
    nothing of it in the cache; a missing file is an error naming its address."""
    root, url = mirror
    _publish(root, "gpt-grids")
    bad = root / "gpt-grids" / "gpt3_5.grd"
    bad.write_bytes(bad.read_bytes()[:-10] + b"0123456789")
    cache = tmp_path / "cache"
    res = _tropobound("data", "fetch", "gpt-grids", env=_env(cache, url))
    assert res.returncode == 1
    assert "gpt3_5.grd" in res.stderr and "refused, not kept" in res.stderr and url in res.stderr
    assert not (cache / "gpt-grids" / "gpt3_5.grd").exists()
    bad.unlink()
    res = _tropobound("data", "fetch", "gpt-grids", env=_env(tmp_path / "cache2", url))
    assert res.returncode == 1 and "could not be fetched" in res.stderr and "gpt3_5.grd" in res.stderr


@requires_dataset("gpt-grids")
def test_a_local_copy_is_taken_file_by_file_against_its_checksum(tmp_path, monkeypatch):
    """``--from DIR`` (a machine without network): plain or gzipped files taken where their SHA-256 is the
    registry's; a changed file is refused and not kept."""
    import gzip

    copy = tmp_path / "copy"
    copy.mkdir()
    shutil.copyfile(dataset_file("gpt-grids", "gpt2_5w.grd"), copy / "gpt2_5w.grd")
    with gzip.open(copy / "gpt3_5.grd.gz", "wb") as out:
        out.write(dataset_file("gpt-grids", "gpt3_5.grd").read_bytes())
    monkeypatch.setenv("TROPOBOUND_DATA", str(tmp_path / "cache"))
    assert not datasets.is_filled("gpt-grids")
    assert datasets.from_copy("gpt-grids", copy) == tmp_path / "cache" / "gpt-grids"
    assert datasets.is_filled("gpt-grids")
    monkeypatch.setenv("TROPOBOUND_DATA", str(tmp_path / "cache2"))
    (copy / "gpt2_5w.grd").write_text("not a grid")
    with pytest.raises(InputError, match="gpt2_5w.grd: data set gpt-grids: SHA-256"):
        datasets.from_copy("gpt-grids", copy)
    assert not list((tmp_path / "cache2" / "gpt-grids").glob("*gpt2_5w*"))


def test_a_config_names_only_registered_files(tmp_path, monkeypatch):
    """``dataset:NAME/PATTERN`` matches the registry's names, so no pattern reaches outside the data set's folder;
    an unknown data set or a pattern matching nothing is an error naming the key's value."""
    monkeypatch.setenv("TROPOBOUND_DATA", str(tmp_path))
    with pytest.raises(ConfigError, match="dataset:nope: no such example data set; the data sets are"):
        datasets.resolve("dataset:nope/*")
    for pattern in ("dataset:gpt-grids/../../etc/passwd", "dataset:gpt-grids/*.csv"):
        with pytest.raises(ConfigError, match="no file of data set gpt-grids matches"):
            datasets.resolve(pattern, fetch_missing=False)
    got = datasets.resolve("dataset:gpt-grids/gpt2*", fetch_missing=False)
    assert got == [str(tmp_path / "gpt-grids" / "gpt2_5w.grd")]
    assert datasets.resolve("plain/path/*.nc") == ["plain/path/*.nc"]
    registry = datasets.DATASETS
    assert all(len(h) == 64 for ds in registry.values() for h in ds.files.values())
    assert all("raw.githubusercontent.com" in ds.url and "{file}" in ds.url for ds in registry.values())
    assert all(set(ds.sizes) == set(ds.files) and min(ds.sizes.values()) > 0 for ds in registry.values())


@pytest.fixture
def hostile_server():
    """A local HTTP server whose ``/endless/...`` streams zeros without end and ``/drip/...`` sends a byte every 0.2 s
    (neither declares a length); its address."""

    class Hostile(http.server.BaseHTTPRequestHandler):
        def log_message(self, *a):
            pass

        def do_GET(self):
            self.send_response(200)
            self.end_headers()
            try:
                while True:
                    self.wfile.write(b"\0" * (1 << 16) if self.path.startswith("/endless") else b"x")
                    self.wfile.flush()
                    if self.path.startswith("/drip"):
                        threading.Event().wait(0.2)
            except OSError:  # the client went away
                pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Hostile)
    server.daemon_threads = True
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


@pytest.mark.parametrize("kind", ["endless", "drip"])
def test_an_endless_or_dripping_server_ends_the_fetch_by_its_size_or_deadline_and_keeps_nothing(
    hostile_server, tmp_path, kind
):
    """A server that streams without end is stopped as the download passes the registry's size; one that drips a
    byte at a time (each read well within the read timeout) by the deadline, ``$TROPOBOUND_DATA_TIMEOUT`` plus the
    size at ``$TROPOBOUND_DATA_MIN_RATE``. Either is an error naming the file and its address, exit 1, within the
    deadline, and the cache holds no file of the data set, partial or temporary."""
    import time

    cache = tmp_path / "cache"
    env = _env(cache, f"{hostile_server}/{kind}") | {"TROPOBOUND_DATA_TIMEOUT": "2", "TROPOBOUND_DATA_MIN_RATE": "1e6"}
    t0 = time.monotonic()
    res = _tropobound("data", "fetch", "gpt-grids", env=env)
    took = time.monotonic() - t0
    assert res.returncode == 1, res.stderr
    why = "passed the registry's size, 752490 bytes" if kind == "endless" else "ran past its deadline of 2.0 s"
    assert f"{hostile_server}/{kind}/gpt-grids/gpt2_5w.grd" in res.stderr and "gpt2_5w.grd stopped" in res.stderr
    assert why in res.stderr, res.stderr
    assert took < 30  # the interpreter's start and the deadline, never the drip's thousands of seconds
    assert [p for p in cache.rglob("*") if p.is_file()] == []


def test_a_failure_keeps_its_cause_and_a_bad_setting_is_named(tmp_path, monkeypatch):
    """A refused connection is 'could not be fetched' with the cause chained (not a checksum refusal); a download
    setting that is not a positive number is an error naming the variable."""
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setenv("TROPOBOUND_DATA", str(tmp_path / "cache"))
    monkeypatch.setenv("TROPOBOUND_DATA_URL", f"http://127.0.0.1:{port}")
    with pytest.raises(InputError, match="could not be fetched") as err:
        datasets.fetch("gpt-grids")
    assert err.value.__cause__ is not None and "refused, not kept" not in str(err.value)
    monkeypatch.setenv("TROPOBOUND_DATA_MIN_RATE", "-3")
    with pytest.raises(ConfigError, match=r"\$TROPOBOUND_DATA_MIN_RATE: '-3' must be a positive finite number"):
        datasets.fetch("gpt-grids")


def test_a_stale_bundled_file_is_replaced(tmp_path, monkeypatch):
    """The files shipped with the package are hashed: a cache's copy that differs (an older release's) is replaced
    by the package's, bytes equal."""
    from importlib import resources

    monkeypatch.setenv("TROPOBOUND_DATA", str(tmp_path))
    folder = tmp_path / "suominet-arizona"
    folder.mkdir()
    (folder / "stations.csv").write_text("id,lat\nOLD,0\n")
    datasets.resolve("dataset:suominet-arizona/stations.csv", fetch_missing=False)
    assert (folder / "stations.csv").read_text() == "id,lat\nOLD,0\n"  # fetch_missing=False touches nothing
    datasets._copy_bundled(datasets.DATASETS["suominet-arizona"], folder)
    packaged = resources.files("tropobound").joinpath("data", "suominet_arizona_stations.csv").read_bytes()
    assert (folder / "stations.csv").read_bytes() == packaged


def test_a_fresh_clone_fetches_the_data_sets_whose_address_answers(mirror, tmp_path, monkeypatch):
    """The suite's start (conftest.pytest_configure) without ../shared: a data set whose address answers is fetched
    into the cache (checksums verified), so its tests run; one whose address does not answer is left for its tests
    to skip, naming the command; ``TROPOBOUND_TEST_OFFLINE=1`` fetches nothing."""
    import types

    import conftest

    root, url = mirror
    _publish(root, "gpt-grids")  # the mirror serves this data set only
    monkeypatch.setattr(conftest, "SHARED", tmp_path / "no-shared")
    monkeypatch.setenv("TROPOBOUND_DATA_URL", url)
    monkeypatch.setenv("TROPOBOUND_DATA", str(tmp_path / "offline"))
    monkeypatch.setenv("TROPOBOUND_TEST_OFFLINE", "1")
    conftest.pytest_configure(types.SimpleNamespace())
    assert not datasets.is_filled("gpt-grids")
    monkeypatch.setenv("TROPOBOUND_DATA", str(tmp_path / "cache"))
    monkeypatch.delenv("TROPOBOUND_TEST_OFFLINE")
    conftest.pytest_configure(types.SimpleNamespace())
    assert datasets.is_filled("gpt-grids") and not datasets.is_filled("suominet-arizona")
    assert "tropobound data fetch suominet-arizona" in conftest.requires_dataset("suominet-arizona").kwargs["reason"]
