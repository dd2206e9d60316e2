"""Units and constants: the length units of residual files, the IMU units, degrees and gravity."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from tropobound.errors import InputError

__all__ = ["G0", "DEG", "UNIT_SCALE", "UNITS", "SI", "to_si", "decibel_attrs"]

G0 = 9.80665  # standard gravity, m/s**2 per g


DEG = np.pi / 180.0


#: Accepted length units and their factor to metres.
UNIT_SCALE: Mapping[str, float] = {
    "m": 1.0,
    "meter": 1.0,
    "meters": 1.0,
    "metre": 1.0,
    "metres": 1.0,
    "cm": 1e-2,
    "centimeter": 1e-2,
    "centimeters": 1e-2,
    "centimetre": 1e-2,
    "centimetres": 1e-2,
    "mm": 1e-3,
    "millimeter": 1e-3,
    "millimeters": 1e-3,
    "millimetre": 1e-3,
    "millimetres": 1e-3,
}


# unit string -> (kind, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    "rad/s": ("gyro", 1.0),
    "rad s-1": ("gyro", 1.0),
    "deg/s": ("gyro", DEG),
    "degree/s": ("gyro", DEG),
    "deg s-1": ("gyro", DEG),
    "deg/h": ("gyro", DEG / 3600.0),
    "mrad/s": ("gyro", 1e-3),
    "m/s2": ("accel", 1.0),
    "m/s^2": ("accel", 1.0),
    "m s-2": ("accel", 1.0),
    "m/s**2": ("accel", 1.0),
    "g": ("accel", G0),
    "mg": ("accel", 1e-3 * G0),
    "ug": ("accel", 1e-6 * G0),
}


SI = {"gyro": "rad/s", "accel": "m/s2"}


def to_si(unit: str, where: str) -> tuple[str, float]:
    """``(kind, factor)`` of a unit string; an error naming ``where`` if it is not an IMU unit."""
    key = str(unit).strip()
    if key not in UNITS:
        raise InputError(where, f"unknown units {unit!r}; known: {', '.join(UNITS)}")
    return UNITS[key]


def decibel_attrs(long_name: str) -> dict[str, str]:
    """NetCDF attributes of a level in decibels, ``10 log10`` of a power ratio.

    UDUNITS (and so CF) has no logarithmic units: the value is dimensionless,
    ``units = "1"``, and the ``long_name`` says it is in dB.
    """
    return {"units": "1", "long_name": f"{long_name}, dB (10 log10 of the power ratio)"}
