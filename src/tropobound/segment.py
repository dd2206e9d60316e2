"""Quasi-stationary segments of a station's series (paper, Section 5.1.1).

A segment is a half-open index range ``[start, stop)`` of the station's
series, with the category the classification gave it and the reason. Only
segments whose category is not ``"fault"`` enter the envelope (Eq. 19).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Segment", "CATEGORIES", "whole_series", "correlation_time"]

#: Categories of the paper's Figure 1, plus ``unclassified`` when
#: segmentation is switched off.
CATEGORIES = ("wss", "slow", "unstable", "fault", "unclassified")


@dataclass(frozen=True)
class Segment:
    """One segment of a station's series.

    Attributes
    ----------
    start, stop : int
        Sample indices, half-open ``[start, stop)``.
    category : str
        One of :data:`CATEGORIES`.
    reason : str
        Why the segment has this category, in words.
    """

    start: int
    stop: int
    category: str
    reason: str

    def __post_init__(self) -> None:
        if self.category not in CATEGORIES:
            raise ValueError(f"unknown category {self.category!r}")
        if not 0 <= self.start < self.stop:
            raise ValueError(f"empty or negative segment [{self.start}, {self.stop})")

    @property
    def in_envelope(self) -> bool:
        """Faults are excluded from the stochastic model (Appendix A)."""
        return self.category != "fault"


def whole_series(x: np.ndarray) -> list[Segment]:
    """The whole record, from its first to its last valid sample, as one segment."""
    valid = np.flatnonzero(np.isfinite(x))
    if valid.size == 0:
        raise ValueError("no valid sample")
    return [Segment(int(valid[0]), int(valid[-1]) + 1, "unclassified", "segmentation off: whole record is one segment")]


def correlation_time(acf: np.ndarray, dt: float) -> float:
    """1/e correlation time, s, from a sample ACF at lags ``0, dt, 2 dt, ...``.

    Linear interpolation between the lags that straddle ``acf[0]/e``;
    ``inf`` when the ACF stays above it over the whole lag range.
    """
    r = np.asarray(acf, dtype=float)
    if not r[0] > 0:
        return float("nan")
    target = r[0] / np.e
    below = np.flatnonzero(r < target)
    if below.size == 0:
        return float("inf")
    k = int(below[0])
    r0, r1 = r[k - 1], r[k]
    return float((k - 1 + (r0 - target) / (r0 - r1)) * dt)
