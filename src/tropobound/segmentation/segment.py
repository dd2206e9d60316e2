"""Quasi-stationary segments of a station's series (paper, Section 5.1.1).

A segment is a half-open index range ``[start, stop)`` of the station's
series, with the category the classification gave it and the reason. Only
segments whose category is not ``"fault"`` enter the envelope (Eq. 19).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tropobound.config_types import ClassificationSection, SegmentationSection
from tropobound.segmentation.changepoints import changepoints, window_samples
from tropobound.segmentation.classify import (
    ClassifyParams,
    block_means,
    classify_segment,
    detect_faults,
    spectral_shape,
)
from tropobound.spectral.acf import sample_acf
from tropobound.spectral.psd import lag01

__all__ = [
    "CATEGORIES",
    "Segment",
    "whole_series",
    "correlation_time",
    "SegmentParams",
    "mask_faults",
    "segment_station",
]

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
    stats: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        """Refuse an unknown category or an empty or negative span."""
        if self.category not in CATEGORIES:
            raise ValueError(f"unknown category {self.category!r}")
        if not 0 <= self.start < self.stop:
            raise ValueError(f"empty or negative segment [{self.start}, {self.stop})")

    @property
    def in_envelope(self) -> bool:
        """Faults are excluded from the stochastic model (Appendix A)."""
        return self.category != "fault"


def whole_series(x: np.ndarray) -> list[Segment]:
    """Return the whole record, from its first to its last valid sample, as one segment."""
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


#: The segmentation parameters: the ``segmentation`` section of the configuration, typed
#: (:class:`tropobound.config_types.SegmentationSection`, with each threshold's reason).
SegmentParams = SegmentationSection


def mask_faults(x: np.ndarray, segments: list) -> np.ndarray:
    """Return a copy of ``x`` with the epochs of every fault (``in_envelope`` False) set to NaN."""
    out = np.array(x, dtype=float, copy=True)
    for s in segments:
        if not getattr(s, "in_envelope", False):
            out[s.start : s.stop] = np.nan
    return out


def _tau_pairs(x: np.ndarray, dt: float, K: int) -> tuple[float, int]:
    """1/e correlation time (s) and the fewest valid pairs over lags 0..K."""
    nv = int(np.isfinite(x).sum())
    if nv < 3:
        return float("nan"), 0
    # single precision: only the 1/e crossing is wanted here
    R, n = sample_acf(x, min(K, nv - 1, x.size - 1), dtype=np.float32)
    R = np.where(n > 0, R, np.nan)
    return correlation_time(R, dt), int(n.min()) if R.size == K + 1 else 0


def segment_station(
    x: np.ndarray,
    dt: float,
    T2: float,
    params: SegmentParams = SegmentationSection(),
    cls: ClassifyParams = ClassificationSection(),
) -> list[Segment]:
    """Split one station's record into quasi-stationary segments, classify them, find faults.

    1. Faults (Appendix A): :func:`tropobound.classify.detect_faults`; their
       epochs are excluded from everything that follows.
    2. Variance change points: the series is prewhitened
       (``e[i] = x[i] - phi x[i-1]``, ``phi`` its lag-one autocorrelation),
       which makes it nearly white whatever its correlation time, so that
       the log mean squares ``z`` of its sub-windows of ``block_s`` are close
       to independent Gaussian with a common variance ``v`` under the null
       (estimated robustly from ``median |diff z|``). Changes in the mean of
       ``z`` (i.e. in the variance of ``x``) are found by PELT with the
       least-squares cost (``ruptures.KernelCPD``, linear kernel; by windows
       of a year, :func:`tropobound.segmentation.changepoints.changepoints`) and the BIC
       penalty ``2 v ln n`` per change point (two parameters each: location
       and level). Blocks without data are dropped first, so gaps are never
       change points. The minimum segment is ``max(min_corr_times tau,
       min_length_T2 T2)`` with ``tau`` the station's correlation time.
    3. Each segment's own correlation time is checked against the ten
       correlation times of Section 5.1.1; a segment too short is merged with
       the neighbour of closer variance (recorded in its reason) until all
       pass or one segment is left, which is then flagged.
    4. Each segment is classified (:func:`tropobound.classify.classify_segment`),
       instability being tested once on the whole fault-masked record
       (:func:`tropobound.classify.spectral_shape`).

    Parameters
    ----------
    x : numpy.ndarray
        Residuals, m; NaN for missing epochs.
    dt : float
        Sample interval, s.
    T2 : float
        Window end, s (the ACF lag range).
    params : SegmentParams
    cls : ClassifyParams

    Returns
    -------
    list of Segment
        In time order. Fault segments overlap no other segment's data: their
        epochs are masked out of the neighbouring segments' PSDs.
    """
    if params.method == "none":
        return whole_series(x)
    if params.method != "changepoint":
        raise ValueError(f"unknown segmentation method {params.method!r}")
    K = int(np.ceil(T2 / dt - 1e-9))
    faults, xm, shape, fault_note = _screen_faults(x, dt, cls)
    valid = np.flatnonzero(np.isfinite(xm))
    first, last = int(valid[0]), int(valid[-1]) + 1
    block = max(int(round(params.block_s / dt)), 1)
    z_all, t_all = _log_block_variance(xm, dt, block)
    # An ACF that has not decayed to 1/e within the lag range gives only tau >= T2: the length
    # rules then use T2 (and the segment's reason says so).
    tau_of: dict[tuple[int, int], tuple[float, int]] = {}  # the merge loop asks again for parts it has seen

    def tau_pairs(a: int, b: int) -> tuple[float, int]:
        if (a, b) not in tau_of:
            tau_of[a, b] = _tau_pairs(xm[a:b], dt, K)
        return tau_of[a, b]

    tau_st = tau_pairs(first, last)[0]
    min_len = max(params.min_corr_times * (tau_st if np.isfinite(tau_st) else K * dt), params.min_length_T2 * T2)
    min_blocks = max(int(np.ceil(min_len / (block * dt))), 2)
    bounds = _variance_changes(z_all, first, last, block, min_blocks, dt)
    bounds, taus, notes = _merge_short(bounds, tau_pairs, xm, z_all, t_all, dt, K, params)
    segments = [
        _classified(a, b, tau, "; ".join(filter(None, (note, fault_note))), z_all, t_all, shape, dt, K, params, cls)
        for (a, b), tau, note in zip(zip(bounds[:-1], bounds[1:]), taus, notes)
    ]
    segments += [_fault_segment(f) for f in faults]
    return sorted(segments, key=lambda s: (s.start, s.category == "fault"))


def _screen_faults(x: np.ndarray, dt: float, cls: ClassifyParams) -> tuple[list, np.ndarray, tuple, str]:
    """Step 1: the faults (Appendix A), the series with them masked, its spectral shape, and a note.

    The shape is tested on the valid span of the masked record. When it is 1/f^n, the fault scan's AR(1)
    model (and its false-alarm rate) does not hold: its candidates are not trusted, the data stay in (the
    conservative side) and the note says so.
    """
    faults = detect_faults(x, dt, cls)
    xm = mask_faults(x, faults)
    shape = _valid_span_shape(xm, dt)
    if not (faults and np.isfinite(shape[1]) and shape[1] < cls.unstable_cost_ratio):
        return faults, xm, shape, ""
    note = (
        f"fault scan not applied: 1/f^n noise, for which its AR(1) model does not hold "
        f"({len(faults)} candidate(s) left in)"
    )
    return [], x, _valid_span_shape(x, dt), note


def _valid_span_shape(x: np.ndarray, dt: float) -> tuple:
    """:func:`~tropobound.segmentation.classify.spectral_shape` of ``x`` from its first to its last valid sample."""
    valid = np.flatnonzero(np.isfinite(x))
    return spectral_shape(x[int(valid[0]) : int(valid[-1]) + 1], dt)


def _log_block_variance(xm: np.ndarray, dt: float, block: int) -> tuple[np.ndarray, np.ndarray]:
    """Step 2's statistic.

    Log mean square of the prewhitened series per block of ``block`` samples, and the blocks' centre times (s); NaN for
    a block without data.
    """
    phi = float(np.clip(lag01(xm)[1], -0.9999, 0.9999))
    e = np.full_like(xm, np.nan)
    e[1:] = xm[1:] - phi * xm[:-1]
    ms, _ = block_means(e * e, block)
    with np.errstate(divide="ignore", invalid="ignore"):
        z_all = np.log(ms)
    z_all[~np.isfinite(z_all)] = np.nan
    return z_all, (np.arange(z_all.size) + 0.5) * block * dt


def _variance_changes(z_all: np.ndarray, first: int, last: int, block: int, min_blocks: int, dt: float) -> list[int]:
    """Step 2: segment bounds (samples) at the changes in the mean of ``z`` found by PELT, BIC penalty."""
    keep = np.flatnonzero(np.isfinite(z_all))
    if keep.size < 2 * min_blocks:
        return [first, last]
    z = z_all[keep]
    d = np.diff(z)
    v = (1.4826 * np.median(np.abs(d - np.median(d)))) ** 2 / 2.0
    if not v > 0:
        return [first, last]
    bk = changepoints(z, min_blocks, 2.0 * v * np.log(z.size), window_samples(block * dt))
    return [first] + [int(keep[int(b)]) * block for b in bk[:-1]] + [last]


def _merge_short(bounds, tau_pairs, xm, z_all, t_all, dt, K, params) -> tuple[list[int], list[float], list[str]]:
    """Step 3 (Section 5.1.1).

    Merge a part shorter than ten of its correlation times, or with too few valid data for its ACF (``min_length_T2 T2``
    of valid samples, a valid pair at every lag), into the neighbour of closer variance, until every part passes or one
    is left. Returns the bounds, each part's correlation time and its note.
    """
    notes = [""] * (len(bounds) - 1)

    def zmean(a: int, b: int) -> float:
        sel = (t_all >= a * dt) & (t_all < b * dt)
        return float(np.nanmean(z_all[sel])) if np.any(np.isfinite(z_all[sel])) else 0.0

    while True:
        tp = [tau_pairs(a, b) for a, b in zip(bounds[:-1], bounds[1:])]
        taus = [t for t, _ in tp]
        short = [
            i
            for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:]))
            if (b - a) * dt < params.min_corr_times * (taus[i] if np.isfinite(taus[i]) else K * dt)
            or tp[i][1] == 0
            or np.isfinite(xm[a:b]).sum() < params.min_length_T2 * K
        ]
        if not short or len(bounds) == 2:
            return bounds, taus, notes
        i = short[0]
        zi = zmean(bounds[i], bounds[i + 1])
        left = abs(zmean(bounds[i - 1], bounds[i]) - zi) if i > 0 else np.inf
        right = abs(zmean(bounds[i + 1], bounds[i + 2]) - zi) if i + 2 < len(bounds) else np.inf
        j = i if left < right else i + 1  # remove the boundary on the closer side
        del bounds[j]
        merged = notes.pop(j - 1 if j > i else i) if len(notes) > 1 else ""
        k = min(j - 1, len(notes) - 1)
        notes[k] = (
            (notes[k] + "; " if notes[k] else "")
            + "merged: a part was shorter than 10 correlation times or had too few valid samples"
            + ("; " + merged if merged else "")
        )


def _classified(a, b, tau, note, z_all, t_all, shape, dt, K, params, cls) -> Segment:
    """Step 4: the segment ``[a, b)`` classified, its length checked, its reason complete."""
    sel = (t_all >= a * dt) & (t_all < b * dt)
    cat, reason, stats = classify_segment(dt, tau, z_all[sel], t_all[sel], shape, cls, K * dt)
    tau_len = tau if np.isfinite(tau) else K * dt
    stats = dict(stats, tau_s=tau, meets_min_length=bool((b - a) * dt >= params.min_corr_times * tau_len))
    if not np.isfinite(tau):
        reason += f"; correlation time beyond the lag range T2 = {K * dt / 3600:g} h (length checked against T2)"
    if not stats["meets_min_length"]:
        reason += f"; FLAG: spans {(b - a) * dt / 86400:.1f} d < {params.min_corr_times:g} correlation times"
    if note:
        reason += "; " + note
    return Segment(a, b, cat, reason, stats)


def _fault_segment(f) -> Segment:
    """Return a fault (Appendix A) as a segment excluded from the PSDs, with its step and detection delay."""
    ramp = (
        f", ramps {f.ramp_s / 3600:g} h; a real-time monitor alarms {f.delay_s / 3600:.1f} h after the start"
        if np.isfinite(f.delay_s)
        else ""
    )
    return Segment(
        f.start,
        f.stop,
        "fault",
        f"mean step of {100 * f.step_m:+.1f} cm (statistic {f.z:+.1f}{ramp}): storm-like transient, excluded "
        "(Appendix A)",
        {"step_m": f.step_m, "fault_z": f.z, "detection_delay_s": f.delay_s},
    )
