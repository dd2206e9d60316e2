"""Troposphere SINEX 1.00 and 2.00 (io.sinex): read by the file's own description, across files, one model."""

import gzip

import numpy as np
import pytest

import tropobound
from tropobound.errors import InputError
from tropobound.io.sinex import read_sinex_tro, resolve_duplicates
from tropobound.stages.gridding import network_fleet as sinex_fleet
from tropobound.synthetic.products import network, write_sinex_tro
from tropobound.troposphere import ztd_residuals

DT = 3600.0
DAY = int(86400 / DT)


@pytest.fixture(scope="module")
def net():
    return network(4, 56, DT, seed=11, start="2021-03-01")


def _daily_v1(tmp, net):
    return [
        write_sinex_tro(
            tmp / f"D{d:02d}.TRO", net, version="1.00", span=slice(d * DAY, (d + 1) * DAY), sample_interval_s=DT
        )
        for d in range(56)
    ]


def _weekly_v2(tmp, net):
    """Weekly 2.00 combinations overlapping by a day (the duplicate epochs), gzipped every other week."""
    out = []
    for w in range(8):
        span = slice(w * 7 * DAY, min((w + 1) * 7 * DAY + DAY, 56 * DAY))
        name = f"W{w}.TRO" + (".gz" if w % 2 else "")
        out.append(write_sinex_tro(tmp / name, net, version="2.00", span=span, sample_interval_s=DT, ztd_unit="m"))
    return out


def test_a_2_00_weekly_combination_is_read_by_its_description(tmp_path, net):
    p = _weekly_v2(tmp_path, net)[1]
    assert p.name.endswith(".gz") and gzip.open(p).read(5) == b"%=TRO"
    tro = read_sinex_tro(p)
    assert tro.version == "2.00" and tro.sampling_s == DT
    assert sorted(tro.solution["station"].unique()) == ["S000", "S001", "S002", "S003"]
    assert list(tro.coords["site_code"]) == ["S00000XYZ", "S00100XYZ", "S00200XYZ", "S00300XYZ"]
    # TROTOT is the third parameter, in m (units 1): back to mm to 0.05 mm (4 decimals of a metre)
    z = tro.solution.query("station == 'S001'")["ztd_mm"].to_numpy()
    np.testing.assert_allclose(z, 1e3 * net.ztd_m[1, 7 * DAY : 15 * DAY], atol=0.051)
    np.testing.assert_allclose(tro.coords[["lat_deg", "lon_deg"]].to_numpy(), net.lat_lon_h[:, :2], atol=1e-6)
    assert tro.solution["time"].iloc[0] == net.time[7 * DAY]  # YYYY:DOY:SSSSS


@pytest.mark.slow
def test_the_same_network_in_both_formats_gives_the_same_stations_and_model(tmp_path, net):
    (tmp_path / "v1").mkdir()
    (tmp_path / "v2").mkdir()
    ds1, rej1 = sinex_fleet(_daily_v1(tmp_path / "v1", net))
    ds2, rej2 = sinex_fleet(_weekly_v2(tmp_path / "v2", net))
    assert list(ds1["station"].values) == list(ds2["station"].values) == ["S000", "S001", "S002", "S003"]
    dup = rej2.query("reason == 'duplicate_file'").set_index("station")["count"]
    assert dup.to_dict() == {s: 7 * DAY for s in ["S000", "S001", "S002", "S003"]}  # 7 overlapping days
    assert "duplicate_file" not in set(rej1["reason"])
    np.testing.assert_allclose(ds1["ztd"].values, ds2["ztd"].values, atol=0.051, equal_nan=True)
    cfg = {"window": {"T1_s": 6 * 3600.0, "T2_s": 12 * 3600.0}, "validation": {"min_valid_factor": 5}}
    fits = [tropobound.fit_bound(ztd_residuals(ds, "mops", None), config=cfg).fit for ds in (ds1, ds2)]
    assert fits[1].sigma == pytest.approx(fits[0].sigma, rel=0.02) and fits[1].tau == pytest.approx(
        fits[0].tau, rel=0.02
    )


def test_duplicates_are_taken_from_the_file_centred_nearest():
    import pandas as pd

    t = np.array(["2021-01-01T23:00", "2021-01-02T00:00", "2021-01-02T01:00"], dtype="datetime64[ns]")
    a = pd.DataFrame(
        {"station": "A", "time": t, "ztd_mm": [1.0, 2.0, 3.0], "centre": np.datetime64("2021-01-01T12:00")}
    )
    b = pd.DataFrame(
        {"station": "A", "time": t[1:], "ztd_mm": [20.0, 30.0], "centre": np.datetime64("2021-01-02T12:00")}
    )
    kept, dropped = resolve_duplicates([a, b])
    # 00:00 is 12 h from both centres: the later file, whose interval it starts; 01:00 is nearer the second
    assert list(kept["ztd_mm"]) == [1.0, 20.0, 30.0] and dropped.to_dict() == {"A": 2}


def test_two_long_codes_on_one_id_and_undescribed_columns_are_refused(tmp_path, net):
    p = write_sinex_tro(tmp_path / "a.TRO", net, version="2.00", span=slice(0, 24), sample_interval_s=DT)
    text = p.read_text().replace("S00100XYZ", "S00001XYZ")
    p.write_text(text)
    with pytest.raises(InputError, match="site codes S00000XYZ and S00001XYZ both give station id S000"):
        read_sinex_tro(p)
    q = tmp_path / "b.TRO"
    q.write_text(
        write_sinex_tro(tmp_path / "c.TRO", net, version="2.00", span=slice(0, 24), sample_interval_s=DT)
        .read_text()
        .replace(" TROPO PARAMETER UNITS         1e+03 1e+03 1e+03 1e+03\n", "")
    )
    with pytest.raises(
        InputError, match="b.TRO: TROP/DESCRIPTION: 4 TROPO PARAMETER NAMES but 0 TROPO PARAMETER UNITS"
    ):
        read_sinex_tro(q)


def test_a_dry_delay_column_is_not_read_as_the_total(tmp_path, net):
    """Issue 30's case: TRODRY TROTOT STDEV TROWET; the total is the named column, whatever its place."""
    p = write_sinex_tro(tmp_path / "a.TRO", net, version="2.00", span=slice(0, 24), sample_interval_s=DT)
    text = p.read_text().replace("TGNTOT STDDEV TROTOT STDDEV", "TRODRY STDDEV TROTOT STDDEV")
    p.write_text(text.replace(" 0.12 0.05 ", " 1500.0 0.05 "))
    tro = read_sinex_tro(p)
    np.testing.assert_allclose(tro.solution.query("station == 'S000'")["ztd_mm"], 1e3 * net.ztd_m[0, :24], atol=0.051)


def test_1_00_and_2_00_files_of_one_network_mix_and_keep_the_long_code(tmp_path, net):
    a = write_sinex_tro(tmp_path / "D.TRO", net, version="1.00", span=slice(0, 48), sample_interval_s=DT)
    b = write_sinex_tro(tmp_path / "W.TRO", net, version="2.00", span=slice(24, 96), sample_interval_s=DT)
    ds, rej = sinex_fleet([a, b])
    assert list(ds["site_code"].values) == ["S00000XYZ", "S00100XYZ", "S00200XYZ", "S00300XYZ"]
    assert rej.query("reason == 'duplicate_file'")["count"].tolist() == [24] * 4
    c = tmp_path / "X.TRO"
    c.write_text(b.read_text().replace("S00100XYZ", "S00001XYZ").replace(" S00001XYZ", " S00001XYZ", 1))
    d = write_sinex_tro(tmp_path / "Y.TRO", net, version="2.00", span=slice(96, 120), sample_interval_s=DT)
    with pytest.raises(InputError, match="site codes"):
        sinex_fleet([c, d])


def test_a_1_00_site_id_is_read_in_degrees_minutes_seconds(tmp_path, net):
    """SINEX 1.00's SITE/ID gives longitude and latitude as degrees, minutes, seconds (2.00: decimal), the sign
    on the degrees even within a degree of the equator or the meridian (-0)."""
    from tropobound.synthetic.products import dms

    p = write_sinex_tro(tmp_path / "D.TRO", net, version="1.00", span=slice(0, 24), sample_interval_s=DT)
    text = p.read_text()
    a, b = text.index("+TROP/STA_COORDINATES"), text.index("-TROP/STA_COORDINATES\n") + len("-TROP/STA_COORDINATES\n")
    lines = [
        f" {c[:4]}  A 00000M000 P synthetic {dms(lon)} {dms(lat)} {h:7.1f}\n"
        for c, (lat, lon, h) in zip(net.codes, net.lat_lon_h)
    ]
    lines[0] = f" {net.codes[0][:4]}  A 00000M000 P synthetic {dms(-0.25)} {dms(-0.5)} 10.0\n"
    p.write_text(text[:a] + "+SITE/ID\n" + "".join(lines) + "-SITE/ID\n" + text[b:])
    tro = read_sinex_tro(p)
    want = net.lat_lon_h[:, :2].copy()
    want[0] = [-0.5, -0.25]
    np.testing.assert_allclose(tro.coords[["lat_deg", "lon_deg"]].to_numpy(), want, atol=1e-4)


@pytest.mark.parametrize("extra", ["", "*a comment\n", "\n", "   \n"])
def test_each_row_keeps_its_line_number(tmp_path, extra):
    """The ``line`` of every solution row is its line in the file, whether the block is all data lines (numbered
    in order) or holds a comment or an empty line (numbered one by one); a line of spaces is a line without an
    epoch, named."""
    from test_readers import SINEX, sinex_rows

    rows = sinex_rows(20).splitlines(keepends=True)
    text = SINEX.format(rows="".join(rows[:7] + [extra] + rows[7:]))
    p = tmp_path / "d.TRO"
    p.write_text(text)
    want = [k + 1 for k, ln in enumerate(text.splitlines()) if ln.startswith(" WTZR 20:101")]
    if extra.strip() or not extra.startswith(" "):
        assert read_sinex_tro(p).solution["line"].tolist() == want
    else:
        with pytest.raises(InputError, match="line 24: a missing or non-numeric epoch"):
            read_sinex_tro(p)
