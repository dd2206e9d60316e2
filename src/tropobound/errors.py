"""The exceptions of tropobound: bad input, bad configuration.

Every message names where the problem is (the file, the station or the
configuration key) and what it is, so a user can fix it without reading code.
"""

from __future__ import annotations

import os

__all__ = ["InputError", "ConfigError"]


class InputError(ValueError):
    """Bad input: the message names the file, the station (if any) and the problem."""

    def __init__(self, path: str | os.PathLike, problem: str, station: str | None = None):
        self.path = str(path)
        self.station = station
        self.problem = problem
        where = f"{self.path}: station {station!s}: " if station is not None else f"{self.path}: "
        super().__init__(where + problem)


class ConfigError(ValueError):
    """A configuration value that is refused: the message names the key and the problem."""

    def __init__(self, key: str, problem: str):
        self.key = key
        self.problem = problem
        super().__init__(f"config {key}: {problem}")


class GuaranteeBroken(RuntimeError):
    """The Kalman check of a fitted model failed: the model does not bound the actual error variance."""


class BoundViolation(RuntimeError):
    """A model PSD lies below the envelope it is meant to bound."""
