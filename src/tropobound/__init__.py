"""tropobound: high-integrity PSD-bounding error models for GNSS/INS Kalman filters.

Implements the method of Gallon, Joerger & Pervan, "High-Integrity Modeling of
Nonstationary Noise Processes for GNSS/INS Integration", NAVIGATION 73 (2026).
PSDs are two-sided, in (unit)^2/Hz, throughout.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("tropobound")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
