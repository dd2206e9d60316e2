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

__all__ = ["__version__", "export", "fit_bound", "FleetBound", "monitor", "settings"]

#: The library's entry points, imported on first use: ``import tropobound`` stays light (the workflow's
#: small jobs import the package without numpy's stack).
_LAZY = {
    "fit_bound": "tropobound.api",
    "FleetBound": "tropobound.api",
    "monitor": "tropobound.api",
    "export": "tropobound.api",
    "settings": "tropobound.config",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'tropobound' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
