"""NGL station-year archives and Bernese .TRP files (io.networks): grids, counted rejections, clear errors."""

import gzip
import zipfile

import numpy as np
import pytest

from tropobound.errors import InputError
from tropobound.io.networks import read_bernese_trp, read_ngl, read_station_coordinates
from tropobound.stages.gridding import network_fleet, read_ztd_files
from tropobound.synthetic.products import network, write_bernese_trp, write_ngl_archive

DT = 300.0


@pytest.fixture(scope="module")
def net():
    return network(3, 3, DT, seed=5, start="2021-12-31")


def _llh(tmp, net):
    p = tmp / "llh.out"
    rows = [f"{c[:4]} {lat:.5f} {lon % 360:.5f} {h:.1f}" for c, (lat, lon, h) in zip(net.codes, net.lat_lon_h)]
    p.write_text("\n".join(rows) + "\n")
    return p


def _edit_member(archive, member, edit):
    with zipfile.ZipFile(archive) as z:
        items = {n: z.read(n) for n in z.namelist()}
    items[member] = gzip.compress(edit(gzip.decompress(items[member]).decode()).encode())
    with zipfile.ZipFile(archive, "w") as z:
        for n, d in items.items():
            z.writestr(n, d)


def test_ngl_archives_to_a_grid_with_counted_rejections(tmp_path, net):
    paths = [write_ngl_archive(tmp_path, net, i, y) for i in range(3) for y in (2021, 2022)]
    a = tmp_path / "S001.2022.trop.zip"
    # a gap (12 epochs removed), an implausible delay, and 00:00 of the next day repeated in the day before
    last = " S001 22:002:00000"

    def edit(text):
        lines = text.splitlines()
        sol = [k for k, ln in enumerate(lines) if ln.startswith(" S001 22:001")]
        bad = lines[sol[100]].split()
        bad[2] = "9999.0"
        lines[sol[100]] = " " + " ".join(bad)
        extra = lines[sol[-1]].replace(" S001 22:001:86100", last)
        return "\n".join(lines[: sol[10]] + lines[sol[22] : sol[-1] + 1] + [extra] + lines[sol[-1] + 1 :]) + "\n"

    _edit_member(a, "S001.2022.001.trop.gz", edit)
    ds, rej = network_fleet(paths, _llh(tmp_path, net))
    assert list(ds["station"].values) == ["S000", "S001", "S002"]
    counts = rej.query("station == 'S001'").set_index("reason")["count"].to_dict()
    assert counts["implausible"] == 1 and counts["duplicate_file"] == 1
    z = ds["ztd"].sel(station="S001").values
    np.testing.assert_allclose(np.nanmax(np.abs(z[np.isfinite(z)] - 1e3 * _on_grid(ds, net, 1))), 0, atol=0.051)
    assert int(np.isfinite(z).sum()) == 3 * 288 - 12 - 1 - counts.get("outlier", 0)
    site, sol, coords = read_ngl(a)
    assert site == "S001" and sol["gradient_north_mm"].iloc[0] == -0.2 and sol["gradient_east_mm"].iloc[0] == 0.4
    assert coords.loc["S001", "lat_deg"] == pytest.approx(net.lat_lon_h[1, 0], abs=1e-4)


def _on_grid(ds, net, i):
    z = np.full(ds.sizes["time"], np.nan)
    idx = np.searchsorted(ds["time"].values, net.time)
    z[idx] = net.ztd_m[i]
    return z[np.isfinite(ds["ztd"].sel(station=ds["station"].values[i]).values)]


def test_an_ngl_archive_in_metres_or_with_another_layout_is_refused(tmp_path, net):
    p = write_ngl_archive(tmp_path, net, 0, 2022)
    _edit_member(p, "S000.2022.001.trop.gz", lambda t: t.replace(" TROTOT _SIG", " TRODRY _SIG"))
    with pytest.raises(InputError, match=r"S000.2022.trop.zip: S000.2022.001.trop.gz: the solution's columns"):
        read_ngl(p)
    q = write_ngl_archive(tmp_path / ".." / tmp_path.name, net, 0, 2022)

    def metres(text):
        return (
            "\n".join(
                " ".join(ln.split()[:2] + [f"{float(ln.split()[2]) / 1e3:.4f}"] + ln.split()[3:])
                if ln.startswith(" S000 ") and ":" in ln.split()[1]
                else ln
                for ln in text.splitlines()
            ).replace("\nS000 ", "\n S000 ")
            + "\n"
        )

    for member in ("S000.2022.001.trop.gz", "S000.2022.002.trop.gz"):
        _edit_member(q, member, metres)
    with pytest.raises(InputError, match="station S000: every zenith delay is outside the plausible 1-3 m"):
        network_fleet([q], _llh(tmp_path, net))
    r = write_ngl_archive(tmp_path, net, 2, 2022)
    _edit_member(r, "S002.2022.002.trop.gz", lambda t: t.replace(" S002 22:002:00600", " S002 22:002:0x600", 1))
    bad_epoch = r"S002.2022.002.trop.gz: station S002: line 1[0-9]: a missing or non-numeric epoch"
    with pytest.raises(InputError, match=bad_epoch):
        read_ngl(r)


def test_bernese_files_to_a_grid_with_the_overlap_resolved(tmp_path, net):
    a = write_bernese_trp(tmp_path / "A.TRP", net, span=slice(0, 2 * 288))
    b = write_bernese_trp(tmp_path / "B.TRP", net, span=slice(2 * 288 - 12, 3 * 288))  # an hour of overlap
    text = a.read_text().splitlines()
    k = next(i for i, ln in enumerate(text) if ln.startswith(" S002") and " 2022 01 01 06 00 00" in ln)
    text[k] = text[k][:66] + f"{9.0:9.4f}{0.0:9.5f} 0.00110{9.0:8.5f}" + text[k][100:]  # 9 m: implausible
    del text[k + 5 : k + 17]  # an hour's gap
    a.write_text("\n".join(text) + "\n")
    csv = tmp_path / "stations.csv"
    csv.write_text(
        "station,lat_deg,lon_deg,height_m\n"
        + "".join(f"{c[:4]},{lat},{lon},{h}\n" for c, (lat, lon, h) in zip(net.codes, net.lat_lon_h))
    )
    ds, rej = read_ztd_files([a, b], str(csv))
    counts = rej.set_index(["station", "reason"])["count"]
    assert counts[("S002", "implausible")] == 1 and counts[("S000", "duplicate_file")] == 12
    assert int(np.isfinite(ds["ztd"].sel(station="S002").values).sum()) <= 3 * 288 - 12 - 1
    assert read_bernese_trp(a)["domes"].iloc[0] == "10000M001"
    with pytest.raises(InputError, match="Bernese files carry none"):
        network_fleet([a, b])


def test_bernese_malformed_lines_are_named(tmp_path, net):
    p = write_bernese_trp(tmp_path / "A.TRP", net, span=slice(0, 24))
    lines = p.read_text().splitlines()
    lines[9] = lines[9][:92] + f"{3.0:8.5f}" + lines[9][100:]  # TOTAL_U that is not MOD_U + CORR_U
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"A.TRP: station S000: line 10: TOTAL_U 3.0 m is not MOD_U \+ CORR_U"):
        read_bernese_trp(p)
    lines[9] = " S000 10000M001    A    2021 12 31 xx 45 00"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match="A.TRP: line 10: not a Bernese troposphere line"):
        read_bernese_trp(p)
    q = tmp_path / "B.TRP"
    q.write_text("hello\n")
    with pytest.raises(InputError, match="B.TRP: not a Bernese troposphere file"):
        read_bernese_trp(q)


def test_station_coordinates_off_the_earth_are_refused(tmp_path):
    p = tmp_path / "stations.csv"
    p.write_text("station,lat_deg,lon_deg,height_m\nAAAA,999,10,100\n")
    with pytest.raises(InputError, match="stations.csv: station AAAA: latitude 999.*not a place on the Earth"):
        read_station_coordinates(p)
    q = tmp_path / "llh.out"
    q.write_text("BBBB 40.0 250.0 1500.0\n")
    assert read_station_coordinates(q).loc["BBBB", "lon_deg"] == pytest.approx(-110.0)
