"""RTKLIB solution status files (tropobound.io.rtklib): the $TROP records of a PPP run, checked as they are read."""

from __future__ import annotations

import numpy as np
import pytest

from tropobound.errors import InputError
from tropobound.io.rtklib import read_rtklib_stat
from tropobound.io.sinex import ecef_to_geodetic

POS = "$POS,1316,{tow:.3f},6,-3976219.9901,3382374.9079,3652514.7328,4.1617,4.7019,3.8664\n"
CLK = "$CLK,1316,{tow:.3f},6,1,-257625.995,-257660.528,14.834,200.138\n"
TROP = "$TROP,1316,{tow:.3f},6,{rcv},{ztd:.4f},{sd:.4f}\n"


def _write(path, tows, rcv=1, pos=True) -> None:
    lines = []
    for i, tow in enumerate(tows):
        lines += [POS.format(tow=tow)] if pos else []
        lines += [CLK.format(tow=tow), TROP.format(tow=tow, rcv=rcv, ztd=2.45 - 1e-4 * i, sd=0.12 - 1e-4 * i)]
    path.write_text("".join(lines))


def test_a_ppp_status_file_gives_the_station_its_delays_in_mm_at_gps_times_and_its_position(tmp_path):
    """Station from the file name, GPST from week and time of week, the delay and its sd in mm, the quality, the
    line of each record; the position is the mean $POS, on the Earth."""
    path = tmp_path / "0759.pos.stat"
    _write(path, [518400.0, 518430.0, 518459.999])
    sol, coords = read_rtklib_stat(path)
    assert list(sol["station"].unique()) == ["0759"]
    assert str(sol["time"].iloc[0]) == "2005-04-02 00:00:00"  # GPS week 1316, Saturday 00:00 GPST
    assert (sol["time"].iloc[2] - sol["time"].iloc[0]) / np.timedelta64(1, "ms") == 59999
    assert np.allclose(sol["ztd_mm"], [2450.0, 2449.9, 2449.8]) and np.allclose(sol["ztd_std_mm"], [120, 119.9, 119.8])
    assert list(sol["quality"]) == [6, 6, 6] and list(sol["line"]) == [3, 6, 9]
    lat, lon, h = ecef_to_geodetic(-3976219.9901, 3382374.9079, 3652514.7328)
    assert np.allclose(coords.loc["0759"].to_numpy(), [lat, lon, h]) and 35 < lat < 36
    _write(path, [518400.0], pos=False)
    assert read_rtklib_stat(path)[1].empty  # no position: the station csv must give it


@pytest.mark.parametrize(
    ("name", "tows", "rcv", "message"),
    [
        ("0759.pos.stat", [518400.0, 518400.0], 1, r"line 6: \$TROP epoch .* repeats the epoch of line 3"),
        ("0759.pos.stat", [518430.0, 518400.0], 1, r"line 6: \$TROP epoch .* steps back from line 3"),
        ("0759.pos.stat", [518400.0], 2, r"line 3: receiver 2's delays, a relative \(RTK\) run's"),
        ("a b.pos.stat", [518400.0], 1, "station"),
    ],
)
def test_epochs_that_do_not_increase_a_relative_run_and_a_bad_id_are_refused_naming_file_and_line(
    tmp_path, name, tows, rcv, message
):
    path = tmp_path / name
    _write(path, tows, rcv=rcv)
    with pytest.raises(InputError, match=message) as err:
        read_rtklib_stat(path)
    assert name in str(err.value)


def test_a_file_without_delays_or_with_a_malformed_record_is_refused(tmp_path):
    path = tmp_path / "0759.pos.stat"
    path.write_text(POS.format(tow=518400.0) + CLK.format(tow=518400.0))
    with pytest.raises(InputError, match=r"no \$TROP record: the zenith delay was not estimated"):
        read_rtklib_stat(path)
    path.write_text(TROP.format(tow=518400.0, rcv=1, ztd=2.45, sd=0.1) + "$TROP,1316,518430.000,6,1,2.4x,0.1\n")
    with pytest.raises(InputError, match=r"line 2: not a \$TROP record"):
        read_rtklib_stat(path)
