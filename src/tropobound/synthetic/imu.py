"""Synthetic static IMU recordings (white + flicker + random walk per channel) and their true PSD."""

from __future__ import annotations

import numpy as np
import xarray as xr

from tropobound.io.imu import recording_dataset, uniform_times
from tropobound.units import DEG, G0, SI

__all__ = ["DATASHEET", "synthetic_recording", "default_truth", "truth_psd", "line_truth", "binned_truth"]

#: The datasheet row the synthetic default is drawn from, which its recordings name (attribute ``datasheet``).
DATASHEET = "STIM300 (10 g accel)"


def synthetic_recording(name: str, seed: int, hours: float, rate_hz: float, truth: dict) -> xr.Dataset:
    """Return a static recording with known PSD: white + flicker + random walk + a turn-on bias, per channel.

    ``truth`` maps channel -> ``{"kind", "N", "B", "K", "bias_sd"}`` in SI (and optionally ``gravity``: the
    constant the channel reads at rest, m/s^2; the default's accel z reads 9.80665, a level IMU; and ``line``:
    ``{"sigma", "f0", "zeta"}``, a narrow spectral line, :class:`~tropobound.noise.models.SpectralLine`)
    (N: two-sided white level ``N**2``; B: flicker ``B**2/(2 pi f)``; K:
    random walk ``(K/2 pi f)**2``; the bias is drawn from N(0, bias_sd)).
    Flicker noise is synthesised in the frequency domain on the record's DFT
    grid (circular, so its periodogram expectation is exactly the model at
    every DFT frequency above zero); the walk is a cumulative sum, the white
    noise independent samples.
    """
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    n = int(round(hours * 3600 * rate_hz))
    f = np.fft.rfftfreq(n, dt)
    cols = []
    for p in truth.values():
        S = np.zeros_like(f)
        S[1:] = p["B"] ** 2 / (2 * np.pi * f[1:])
        if "line" in p:
            S[1:] += _line(p).sampled_psd(f[1:], dt)
        amp = np.sqrt(S * n / dt)
        spec = amp * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / np.sqrt(2)
        if n % 2 == 0:
            spec[-1] = amp[-1] * rng.standard_normal()
        x = np.fft.irfft(spec, n)
        x += p["N"] / np.sqrt(dt) * rng.standard_normal(n)
        x += np.cumsum(p["K"] * np.sqrt(dt) * rng.standard_normal(n))
        x += p["bias_sd"] * rng.standard_normal() + p.get("gravity", 0.0)
        cols.append(x)
    x = np.column_stack(cols)
    units = [SI[p["kind"]] for p in truth.values()]
    return recording_dataset(name, f"synthetic seed {seed}", uniform_times(n, dt), x, list(truth), units, DATASHEET)


def default_truth() -> dict:
    """Return the generating parameters of the synthetic default.

    A STIM300-like IMU (its datasheet's white and flicker levels, per axis scaled by 0.9/1.0/1.1, with a small random
    walk and the datasheet's turn-on bias).
    """
    from tropobound.noise.allan import FLICKER_FLOOR

    truth = {}
    for k, axis in enumerate("xyz"):
        s = (0.9, 1.0, 1.1)[k]
        truth[f"gyro_{axis}"] = {
            "kind": "gyro",
            "N": s * 0.15 * DEG / 60,
            "B": s * 0.5 * DEG / 3600 / FLICKER_FLOOR,
            "K": s * 0.05 * DEG / 3600 / 60,
            "bias_sd": 5 * DEG / 3600,
        }
    for k, axis in enumerate("xyz"):
        s = (0.9, 1.0, 1.1)[k]
        truth[f"accel_{axis}"] = {
            "kind": "accel",
            "N": s * 0.06 / 60,
            "B": s * 0.05e-3 * G0 / FLICKER_FLOOR,
            "K": s * 2e-4 / 60,
            "bias_sd": 0.75e-3 * G0,
            "gravity": G0 if axis == "z" else 0.0,  # level and at rest: accel z reads 1 g
        }
    return truth


def truth_psd(p: dict, f: np.ndarray, dt: float) -> np.ndarray:
    """Return the two-sided PSD a :func:`synthetic_recording` channel is drawn from, on ``f`` > 0 (sampled form)."""
    from tropobound.noise.models import Flicker, RandomWalk, SumModel, WhiteNoise

    parts = (WhiteNoise(p["N"] ** 2), Flicker(p["B"]), RandomWalk(p["K"]))
    return SumModel(parts + ((_line(p),) if "line" in p else ())).sampled_psd(f, dt)


def _line(p: dict):
    from tropobound.noise.models import SpectralLine

    return SpectralLine(float(p["line"]["sigma"]), float(p["line"]["f0"]), float(p["line"]["zeta"]))


def line_truth(f0: float, sigma: float = 0.02, zeta: float = 0.005) -> dict:
    """Return one accelerometer channel (``accel_x``) with a narrow line at ``f0`` (Hz) well above its white floor."""
    return {
        "accel_x": {
            "kind": "accel",
            "N": 0.06 / 60,
            "B": 1e-9,
            "K": 1e-7,
            "bias_sd": 0.0,
            "line": {"sigma": sigma, "f0": f0, "zeta": zeta},
        }
    }


def binned_truth(p: dict, f: np.ndarray, dt: float, bins_per_decade: int) -> tuple[np.ndarray, np.ndarray]:
    """Return a channel's true PSD as the IMU spectra see it: on their Welch grid ``f`` (Hz, > 0), in their log bins."""
    from tropobound.spectral.psd import log_bins

    fb, sb, _ = log_bins(f, truth_psd(p, f, dt), bins_per_decade)
    return fb, sb
