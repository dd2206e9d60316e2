"""Measured delays read scattered (tropobound.plan, tropobound.stages.gridding): the plan of jobs from names
and headers, and the scattered read equal to the one-process read whatever the cut into jobs."""

import json
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from conftest import dataset_file, snakemake_command
from tropobound.errors import InputError
from tropobound.io.sinex import read_sinex_tro, sinex_site_codes
from tropobound.plan import (
    FileInventory,
    groups_of_stations,
    inventory_years,
    ztd_file_groups,
    ztd_inventory,
)
from tropobound.stages.gridding import (
    GridPlan,
    chunk_size,
    chunk_starts,
    grid_batch,
    network_fleet,
    parse_files,
    parse_group,
    parsed_loader,
    plan_grid,
    read_summary,
)
from tropobound.synthetic.products import network, write_ngl_archive, write_sinex_tro

DAY = 288


@pytest.fixture(scope="module")
def net():
    return network(5, 9, 300.0, seed=12, start="2021-12-28")


@pytest.fixture(scope="module")
def sinex_files(net, tmp_path_factory):
    """Daily 1.00 files and weekly 2.00 combinations overlapping them (duplicates across files)."""
    d = tmp_path_factory.mktemp("sinex")
    daily = [
        write_sinex_tro(d / f"D{k:02d}.TRO", net, version="1.00", span=slice(k * DAY, (k + 1) * DAY)) for k in range(9)
    ]
    weekly = [write_sinex_tro(d / "W00.TRO.gz", net, span=slice(2 * DAY, 9 * DAY))]
    return sorted(map(str, daily + weekly))


def _inv(path, kind, stations, mb):
    return FileInventory(path, kind, tuple(stations), (2021, 2021), mb * 1e6)


def test_groups_keep_a_stations_files_together_and_respect_the_size():
    inv = [
        _inv("A.2020", "ngl", ["A"], 40),
        _inv("A.2021", "ngl", ["A"], 40),
        _inv("B.2021", "ngl", ["B"], 30),
        _inv("C.2021", "ngl", ["C"], 500),
        _inv("D.2021", "ngl", ["D"], 10),
    ]
    assert ztd_file_groups(inv, 100) == [[0, 1], [2], [3], [4]]
    assert ztd_file_groups(inv, 120) == [[0, 1, 2], [3], [4]]
    assert groups_of_stations(inv, [[0, 1, 2], [3], [4]], ["B", "D"]) == [0, 2]
    net = [_inv(f"d{k}", "sinex", ["A", "B"], 60) for k in range(5)]
    assert ztd_file_groups(net, 130) == [[0, 1], [2, 3], [4]]
    assert groups_of_stations(net, [[0, 1], [2, 3], [4]], ["A"]) == [0, 1, 2]
    assert inventory_years(inv) == 1.0


def test_the_inventory_reads_headers_not_solutions(sinex_files, net, tmp_path):
    inv = ztd_inventory(sinex_files)
    want = sorted(c[:4] for c in net.codes)
    for f in inv:
        assert list(f.stations) == want == sorted(set(read_sinex_tro(f.path).solution["station"]))
        assert f.kind == "sinex" and f.years == (2021, 2022) or f.years in ((2021, 2021), (2022, 2022))
    codes, (start, end) = sinex_site_codes(sinex_files[-1])
    assert list(codes) == sorted(net.codes) and start == np.datetime64("2021-12-30T00:00", "ns")
    assert inv[-1].text_bytes == 8 * Path(sinex_files[-1]).stat().st_size
    ngl = write_ngl_archive(tmp_path, net, 2, 2022)
    assert ztd_inventory([ngl])[0] == FileInventory(str(ngl), "ngl", ("S002",), (2022, 2022), 8 * ngl.stat().st_size)
    (tmp_path / "ABCDdy_2015.plt").write_text("1.0 1 1 2300 900 20 50 0 0 0\n")
    with pytest.raises(InputError, match="SuomiNet files and network products in one run"):
        ztd_inventory([ngl, tmp_path / "ABCDdy_2015.plt"])


def _scattered(files, groups, batches, tmp):
    """The workflow's three steps through files: parse each group, plan, grid each batch."""
    summaries, parquet = [], []
    for g, members in enumerate(groups):
        written = parse_group([files[k] for k in members], members, tmp / f"{g}.parquet", tmp / f"{g}.json")
        summaries.append(read_summary(tmp / f"{g}.json"))
        assert summaries[-1] == written
        parquet.append(tmp / f"{g}.parquet")
    plan = plan_grid(summaries, expected=[s for b in batches for s in b])
    plan.to_json(tmp / "grid.json")
    plan = GridPlan.from_json(tmp / "grid.json")
    parts = [grid_batch(parsed_loader(parquet), plan, b, chunk_stations=2) for b in batches]
    return xr.concat([p[0] for p in parts], "station"), pd.concat([p[1] for p in parts], ignore_index=True)


@pytest.mark.parametrize("cut", [[[0, 1, 2], [3, 4, 5, 6, 7, 8, 9]], [[k] for k in range(10)]])
def test_the_scattered_read_equals_the_one_process_read(sinex_files, tmp_path, cut):
    ds1, rej1 = network_fleet(sinex_files)
    ds2, rej2 = _scattered(sinex_files, cut, [["S000", "S001", "S002"], ["S003", "S004"]], tmp_path)
    xr.testing.assert_identical(ds1, ds2)
    pd.testing.assert_frame_equal(
        rej1.sort_values(["station", "reason"], ignore_index=True),
        rej2.sort_values(["station", "reason"], ignore_index=True),
    )
    # each station: 9 days, of which 7 (days 2-8) are in the weekly file too, plus day boundaries
    dup = rej1.query("reason == 'duplicate_file'").set_index("station")["count"]
    assert (dup == 7 * DAY).all() and len(dup) == 5
    assert ds1.sizes["time"] == 2 * 365 * DAY and list(ds1["site_code"].values) == sorted(
        c for c in network(5, 1, 300.0, seed=12).codes
    )


def test_the_plan_refuses_a_listed_station_without_epochs_and_two_samplings(sinex_files, tmp_path):
    _rows, summary = parse_files(sinex_files[:1], [0])
    with pytest.raises(
        InputError, match="station S999: listed in a file.s SITE/ID or coordinates but without any epoch"
    ):
        plan_grid([summary], expected=[*summary["stations"], "S999"])
    other = dict(summary, sampling_s=[30.0])
    with pytest.raises(InputError, match=r"sampling intervals \[30.0, 300.0\] s"):
        plan_grid([summary, other])
    with pytest.raises(InputError, match="give one kind"):
        plan_grid([summary, dict(summary, kind="suominet")])


def test_a_batch_reads_only_its_stations_row_groups(sinex_files, tmp_path):
    """The streamed group holds the in-memory parse's rows, and a read of one station returns its rows only."""
    rows, summary = parse_files(sinex_files, range(len(sinex_files)))
    written = parse_group(sinex_files, range(len(sinex_files)), tmp_path / "g.parquet", tmp_path / "g.json")
    assert written == summary == json.loads((tmp_path / "g.json").read_text())
    got = parsed_loader([tmp_path / "g.parquet"])(["S003"])
    assert set(got["station"]) == {"S003"} and len(got) == (rows["station"] == "S003").sum()
    cols = ["time", "file_no", "ztd_mm", "centre"]  # the same rows, in the file's order rather than by epoch
    pd.testing.assert_frame_equal(
        got[cols].sort_values(["time", "file_no"], ignore_index=True),
        rows.loc[rows["station"] == "S003", cols].sort_values(["time", "file_no"], ignore_index=True),
    )


@pytest.mark.workflow
def test_a_workflow_run_from_ngl_archives_reads_scattered_and_equals_the_library(tmp_path):
    """NGL archives, one parsing job per station (`ztd.group_mb`), two station batches: the residuals the
    PSD batches read (as validation checked them) equal the one-process read's, and every rejection is in
    results/ztd/rejections.csv. (The fit on network products: test_sinex_delays_workflow.)"""
    from tropobound.troposphere import GPT2w, ztd_residuals

    net = network(4, 30, 300.0, seed=4, start="2021-03-01")
    (tmp_path / "ngl").mkdir()
    for i in range(4):
        write_ngl_archive(tmp_path / "ngl", net, i, 2021)
    llh = tmp_path / "ngl" / "llh.out"
    llh.write_text(
        "".join(f"{c[:4]} {a:.6f} {b % 360:.6f} {h:.2f}\n" for c, (a, b, h) in zip(net.codes, net.lat_lon_h))
    )
    (tmp_path / "ngl.yaml").write_text(f"""
window: {{T1_s: 21600, T2_s: 43200}}
psd: {{batch_size: 2, threads: 2}}
ztd: {{files: ["{tmp_path}/ngl/*.trop.zip"], stations_csv: {llh}, models: [mops], group_mb: 0.01}}
""")
    targets = ["results/mops/data/validation.json", "results/ztd/rejections.csv"]  # the stages read what it checked
    cmd = snakemake_command(tmp_path, *targets, "--configfile", str(tmp_path / "ngl.yaml"))
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-3000:]
    assert sorted(p.name for p in (tmp_path / "results/ztd/parsed").glob("*.parquet")) == [
        f"0000{k}.parquet" for k in range(4)
    ]
    files = sorted(str(p) for p in (tmp_path / "ngl").glob("*.zip"))
    ds, rej = network_fleet(files, llh)
    shared_grid = dataset_file("gpt-grids", "gpt2_5w.grd")  # MOPS's geoid, where the data cache holds it
    want = ztd_residuals(ds, "mops", GPT2w(str(shared_grid)) if shared_grid.exists() else None)
    got = xr.open_mfdataset(sorted(str(p) for p in (tmp_path / "results/residuals/mops").glob("*.nc")))
    np.testing.assert_array_equal(got["residual"].values, want["residual"].values)
    assert list(got["station"].values) == ["S000", "S001", "S002", "S003"]
    table = pd.read_csv(tmp_path / "results/ztd/rejections.csv").sort_values(["station", "reason"], ignore_index=True)
    pd.testing.assert_frame_equal(table, rej.sort_values(["station", "reason"], ignore_index=True), check_dtype=False)
    assert json.loads((tmp_path / "results/mops/data/validation.json").read_text())["n_stations"] == 4


def test_row_groups_never_straddle_a_batch(sinex_files, tmp_path):
    """Cut at the batches' first stations, every row group holds one batch's stations: a batch's filtered
    read touches its own row groups only."""
    import pyarrow.parquet as pq

    parse_group(sinex_files, range(len(sinex_files)), tmp_path / "g.parquet", tmp_path / "g.json", split_at=["S002"])
    meta = pq.ParquetFile(tmp_path / "g.parquet").metadata
    col = meta.schema.names.index("station")
    spans = [
        (meta.row_group(i).column(col).statistics.min, meta.row_group(i).column(col).statistics.max)
        for i in range(meta.num_row_groups)
    ]
    assert all((hi < "S002") or (lo >= "S002") for lo, hi in spans)
    assert any(hi == "S001" for _lo, hi in spans) and any(lo == "S002" for lo, _hi in spans)
    assert max(meta.row_group(i).num_rows for i in range(meta.num_row_groups)) <= 1 << 15


def test_chunks_follow_the_record_length():
    """32 station-years a chunk: 32 stations of one year, 16 of two; the row groups' cut points are the first
    station of each chunk of each batch."""
    assert [chunk_size(y) for y in (0.5, 1, 2, 3, 100)] == [32, 32, 16, 10, 1]
    assert chunk_starts([["C", "A", "B"], ["E", "D"]], 16.0) == ["A", "C", "D"]


def test_a_file_of_no_known_kind_is_told_so_by_the_plan_and_the_reader(tmp_path):
    p = tmp_path / "delays.txt"
    p.write_text("%=TRO 2.00\n")
    for read in (ztd_inventory, network_fleet):
        with pytest.raises(InputError, match="delays.txt: not a measured-delay file: SuomiNet .plt, troposphere SINEX"):
            read([p])
