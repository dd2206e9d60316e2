"""MATLAB IMU logs (tropobound.io.imu.read_imu_mat): variables and units from the configuration, the rate given
or read, quantisation measured, and clear errors naming the file and the variable."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.io import savemat

from tropobound.config_types import ImuMatSection
from tropobound.errors import InputError
from tropobound.io.imu import quantisation, read_imu, read_imu_mat
from tropobound.units import DEG, G0

N = 4096


def _log(path, **extra) -> dict:
    rng = np.random.default_rng(0)
    data = {
        "accReading": 1e-3 * rng.standard_normal((N, 3)) + [0, 0, 1],
        "gyroReading": 0.05 * rng.standard_normal((3, N)),  # 3 x N: MATLAB users store both ways
    } | extra
    savemat(path, data)
    return data


def test_the_named_variables_become_si_channels_at_the_files_rate(tmp_path):
    path = tmp_path / "ch104.mat"
    data = _log(path, fs=100.0)
    rec = read_imu(path, mat=ImuMatSection(variables={"accReading": "g", "gyroReading": "deg/s"}))
    assert list(rec["channel"].values) == ["accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z"]
    assert rec.attrs["recording"] == "ch104" and "datasheet" not in rec.attrs
    dt = np.diff(rec["time"].values[:2])[0] / np.timedelta64(1, "ns") / 1e9
    assert dt == pytest.approx(0.01)
    assert np.allclose(rec["signal"].sel(channel="accel_z").values, data["accReading"][:, 2] * G0)
    assert np.allclose(rec["signal"].sel(channel="gyro_y").values, data["gyroReading"][1] * DEG)
    assert list(rec["source_units"].values) == ["g"] * 3 + ["deg/s"] * 3


def test_the_rate_from_the_config_or_a_time_vector_and_the_naming_rule(tmp_path):
    path = tmp_path / "log.mat"
    _log(path, time=np.arange(N) / 200.0)
    rec = read_imu_mat(path, {}, None, {"accel": "g", "gyro": "deg/s"})  # acc*/gyr* with channel_units
    assert rec.sizes["channel"] == 6
    assert np.diff(rec["time"].values[:2])[0] == np.timedelta64(5, "ms")
    rec = read_imu_mat(path, {"accReading": "g"}, 50.0)
    assert rec.sizes["channel"] == 3 and np.diff(rec["time"].values[:2])[0] == np.timedelta64(20, "ms")
    gap = np.arange(N) / 200.0
    gap[N // 2 :] += 1.0  # a second missing: the time vector's own epochs, judged by the contract
    _log(path, time=gap)
    with pytest.raises(InputError, match="irregular time steps"):
        read_imu_mat(path, {"accReading": "g"})


@pytest.mark.parametrize(
    ("variables", "rate", "extra", "message"),
    [
        ({"accel": "g"}, 100.0, {}, r"no variable accel \(imu.mat.variables\); the file has: accReading \(4096, 3\)"),
        ({"accReading": "furlong"}, 100.0, {}, "variable accReading: unknown units 'furlong'"),
        ({"accReading": "g"}, None, {}, r"no sample rate: give imu.mat.rate_hz"),
        ({}, 100.0, {}, r"name the variables and their units \(imu.mat.variables"),
        ({"name": "g"}, 100.0, {"name": "ch104"}, "variable name: <U5 .*not a numeric N-vector"),
        ({"accReading": "g", "short": "g"}, 100.0, {"short": np.zeros(10)}, "the variables differ in length"),
    ],
)
def test_a_missing_variable_rate_or_unit_is_an_error_naming_the_file_and_variable(
    tmp_path, variables, rate, extra, message
):
    path = tmp_path / "log.mat"
    _log(path, **extra)
    with pytest.raises(InputError, match=message) as err:
        read_imu_mat(path, variables, rate)
    assert "log.mat" in str(err.value)


def test_a_v73_file_is_refused_with_how_to_save_it(tmp_path):
    path = tmp_path / "v73.mat"
    text = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, HDF5 schema 1.00 ."
    path.write_bytes(text.ljust(116) + b"\x00" * 8 + b"\x00\x02IM" + b"\x00" * 512)  # the v7.3 header: 0x0200
    with pytest.raises(InputError, match=r"v73.mat: a MATLAB v7.3 \(HDF5\) file, which is not read: save it as v7"):
        read_imu_mat(path, {"accReading": "g"}, 100.0)


def test_quantisation_counts_levels_and_the_least_step():
    x = np.column_stack([np.round(np.linspace(-1, 1, 1000) / 0.25) * 0.25, np.linspace(0, 1, 1000)])
    levels, steps = quantisation(x)
    assert list(levels) == [9, 1000] and steps[0] == pytest.approx(0.25) and steps[1] == pytest.approx(1 / 999)
