"""Tropospheric delay models against published numbers."""

import numpy as np
import pytest

from conftest import dataset_file, requires_dataset
from tropobound.troposphere import GPT2w, askne_nordius_zwd, met_zwd, mops_table, mops_zenith, saastamoinen_zhd

GRID = dataset_file("gpt-grids", "gpt2_5w.grd")

# TU Wien gpt2_5w.m outputs quoted in ../shared/data/gpt_grids/SOURCE.md (Orekit tests)
GPT2W_CASES = [
    (
        56141.0,
        48.20,
        16.37,
        156,
        1002.555031902,
        22.121274184,
        16.716708631,
        281.105772206,
        2.696356799,
        0.001264669,
        0.000572557,
    ),
    (
        58939.5,
        77.5,
        137.5,
        0,
        1020.047182276,
        -19.053324536,
        1.190041916,
        249.890425603,
        1.775637732,
        0.001174547,
        0.000579181,
    ),
    (
        58939.5,
        80.0,
        120.0,
        100,
        1005.468561351,
        -20.146149484,
        0.980537646,
        249.160977382,
        1.629659768,
        0.001172082,
        0.000582310,
    ),
]


@requires_dataset("gpt-grids")
@pytest.mark.parametrize("case", GPT2W_CASES)
def test_gpt2w_matches_tu_wien_to_printed_decimals(case):
    mjd, lat, lon, h, p, T, e, Tm, la, ah, aw = case
    r = GPT2w(GRID)(mjd, lat, lon, h)
    for got, want in ((r.p, p), (r.T, T), (r.e, e), (r.Tm, Tm), (r.la, la), (r.ah, ah), (r.aw, aw)):
        assert abs(float(got[0]) - want) < 5e-10, (got, want)


@requires_dataset("gpt-grids")
def test_gpt2w_vectorised_and_delays():
    g = GPT2w(GRID)
    r = g(np.array([56141.0, 56141.0 + 182.6]), 48.2, 16.37, 156)
    assert r.p.shape == (2,) and r.p[0] != r.p[1]
    zhd, zwd = r.zhd(48.2, 156), r.zwd()
    assert np.all((2.2 < zhd) & (zhd < 2.35)) and np.all((0.0 < zwd) & (zwd < 0.4))


def test_gpt2w_rejects_bad_grid(tmp_path):
    bad = tmp_path / "g.grd"
    bad.write_text("% header\n1 2 3\n")
    with pytest.raises(ValueError, match="2592 rows"):
        GPT2w(bad)
    with pytest.raises(FileNotFoundError):
        GPT2w(tmp_path / "none.grd")


def test_mops_table_is_the_published_one():
    t = mops_table()
    assert t.shape == (5, 11)
    np.testing.assert_array_equal(t[:, 0], [15, 30, 45, 60, 75])
    assert t[2, 1] == 1015.75 and t[3, 2] == 272.15 and t[1, 8] == 8.85  # P0, T0, dxi of e at 30 deg


def test_mops_zenith_published_values_at_15_deg():
    """At |lat| <= 15 deg the parameters have no seasonal term: sea-level delays follow from the table."""
    d_hyd, d_wet = mops_zenith(10.0, 0.0, 100.0)
    assert float(d_hyd) == pytest.approx(1e-6 * 77.604 * 287.054 * 1013.25 / 9.784, rel=1e-12)
    assert float(d_hyd) == pytest.approx(2.3071, abs=1e-4)
    z_wet = 1e-6 * 382000 * 287.054 / (9.784 * 3.77 - 0.0063 * 287.054) * 26.31 / 299.65
    assert float(d_wet) == pytest.approx(z_wet, rel=1e-12)
    # season: northern minimum at D_min = 28, southern six months later
    h_n, _ = mops_zenith(45.0, 500.0, 28.0)
    h_s, _ = mops_zenith(-45.0, 500.0, 211.0)
    assert float(h_n) == pytest.approx(float(h_s), rel=1e-12)
    # height: decreasing delay
    a, _ = mops_zenith(45.0, np.array([0.0, 1000.0, 2000.0]), 100.0)
    assert np.all(np.diff(a) < 0)


def test_saastamoinen_and_askne_nordius():
    # standard atmosphere at 45 deg, sea level: 2.3069 m (Davis et al. 1985 constant 0.0022768 m/hPa)
    assert float(saastamoinen_zhd(1013.25, 45.0, 0.0)) == pytest.approx(0.0022768 * 1013.25, rel=1e-12)
    assert float(saastamoinen_zhd(1013.25, 0.0, 0.0)) == pytest.approx(0.0022768 * 1013.25 / (1 - 0.00266), rel=1e-12)
    zwd = float(askne_nordius_zwd(16.716708631, 281.105772206, 2.696356799))
    assert 0.1 < zwd < 0.2
    # met-driven: 0 RH gives 0; saturation pressure at 20 C is 23.4 hPa
    assert float(met_zwd(20.0, 0.0)) == 0.0
    assert float(met_zwd(20.0, 100.0, tm=281.1, lam=2.7)) == pytest.approx(
        float(askne_nordius_zwd(6.1078 * np.exp(17.27 * 20 / 257.3), 281.1, 2.7)), rel=1e-12
    )
