"""Storm faults (Appendix A): a generalised likelihood ratio for a box-shaped mean change in AR(1) noise.

The paper's event (Hurricane Lane at KOKV) moves the residual's mean by
about 10 cm within a day and holds it for a week. At a quiet station the
shift alone stands out; at a noisy one (a FOGM of 5 cm and a day's
correlation time) the station's own wander is as large, and what gives the
storm away is the pair of edges, far steeper than the FOGM's increments,
framing a sustained shift. A matched filter uses both.

Model. The residual's block means ``y`` (``fault_block_s``, 1 h) are AR(1)
noise, ``y[k] = phi y[k-1] + u[k]``, plus possibly a trapezoid ``A r[k]``:
zero, a linear ramp of ``R`` blocks up to 1, a plateau to block ``b``, a
ramp of ``R`` blocks down. Whitening, ``e[k] = y[k] - phi y[k-1]``, turns the
noise into white ``u`` (scale ``s``, estimated robustly and locally, so that
the edges and seasons do not bias it) and the template into ``w = r - phi
r(-1)``: the sustained shift appears as ``(1 - phi) A`` per block, each edge
as a spike of about ``A`` (spread over the ramp). The statistic of a
candidate is

``z = (w . e) / (s |w|)``, with amplitude ``A = (w . e) / |w|^2``,

normal under no fault; its square is the GLR. For each duration and ramp
of the scan, ``w . e`` at every start is one correlation
(:func:`scipy.signal.oaconvolve`). A fault is the best candidate with
``|z| >= fault_threshold`` and ``|A| >= fault_min_step_m``; candidates
overlapping it are dropped and the search repeats.

Missing blocks are filled by linear interpolation before whitening (the
whitened series is then near zero there, adding nothing); blocks with
fewer than half their samples are missing.

The detection delay a real-time monitor would have is the time from the
fault's start until the one-sided statistic of its rising edge and
plateau, using only the blocks up to then, first reaches the threshold
(:func:`detection_delay`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "BoxFault",
    "FaultScan",
    "fault_scan",
    "robust_lag1",
    "whiten_ar1",
    "local_scale",
    "trapezoid",
    "scan_boxes",
    "detect_boxes",
    "detection_delay",
    "edge_statistics",
]


@dataclass(frozen=True)
class BoxFault:
    """A detected box-shaped mean change, in blocks: ``[start, stop)``, ramps of ``ramp`` blocks.

    ``amplitude`` is the estimated step (units of the series), ``z`` its
    statistic, ``delay`` the real-time detection delay in blocks (NaN: not
    reached with past data alone).
    """

    start: int
    stop: int
    ramp: int
    amplitude: float
    z: float
    delay: float = float("nan")


@dataclass(frozen=True)
class FaultScan:
    """The whitened block means and the noise they were whitened with."""

    e: np.ndarray  # whitened block means (e[0] = 0)
    phi: float  # AR(1) coefficient of the block means
    scale: np.ndarray  # local robust scale of e, per block


def _mad2(v: np.ndarray) -> float:
    return float((1.4826 * np.median(np.abs(v - np.median(v)))) ** 2) if v.size else 0.0


def robust_lag1(y1: np.ndarray, y0: np.ndarray) -> float:
    """Lag-1 autocorrelation robust to a storm's shift (Gnanadesikan-Kettenring, MAD scales).

    ``(S(y1 + y0)**2 - S(y1 - y0)**2) / (S(y1 + y0)**2 + S(y1 - y0)**2)`` with
    ``S`` the MAD scale: a shift held by a minority of the blocks moves
    neither median, where the ordinary estimate is pulled toward 1.
    """
    a, b = _mad2(y1 + y0), _mad2(y1 - y0)
    return float((a - b) / (a + b)) if a + b > 0 else 0.0


def whiten_ar1(y: np.ndarray, phi: float | None = None) -> tuple[np.ndarray, float]:
    """``e[k] = y[k] - phi y[k-1]`` (``e[0] = 0``) after filling NaNs linearly; ``phi`` the lag-1 autocorrelation.

    ``y`` is centred on its median first; ``phi`` is clipped to ``[0, 0.999]``.
    """
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    if ok.sum() < 3:
        return np.zeros_like(y), 0.0
    idx = np.arange(y.size)
    z = np.interp(idx, idx[ok], y[ok]) - np.median(y[ok])
    if phi is None:
        phi = robust_lag1(z[1:][ok[1:] & ok[:-1]], z[:-1][ok[1:] & ok[:-1]])
    phi = float(np.clip(phi, 0.0, 0.999))
    e = np.zeros_like(z)
    e[1:] = z[1:] - phi * z[:-1]
    e[~ok] = 0.0  # a filled block carries no information (and must not shrink the noise scale)
    return e, phi


def local_scale(e: np.ndarray, window: int, valid: np.ndarray | None = None) -> np.ndarray:
    """Robust scale of ``e`` around each block: 1.4826 x the median |e| over a centred ``window`` (blocks).

    A median ignores the few large whitened values of a storm's edges, and a
    window of weeks follows a seasonal change of the noise. Blocks not
    ``valid`` (filled over a gap) are left out of the median.
    """
    import pandas as pd

    a = pd.Series(np.where(np.ones(e.size, bool) if valid is None else valid, np.abs(e), np.nan))
    med = a.rolling(max(int(window), 3), center=True, min_periods=max(int(window) // 4, 3)).median()
    s = 1.4826 * med.bfill().ffill().to_numpy()
    overall = 1.4826 * float(np.nanmedian(a.to_numpy())) if e.size else 0.0
    # a stretch of constant (e.g. filled) data has a zero median: never below a tenth of the record's scale
    return np.where(np.isfinite(s), np.maximum(s, 0.1 * overall), overall)


def fault_scan(y: np.ndarray, scale_window: int) -> FaultScan:
    """Whiten the block means ``y`` (NaN: missing) as AR(1) noise, with their local robust scale.

    :func:`whiten_ar1`, and :func:`local_scale` over ``scale_window`` blocks, filled blocks left out.
    """
    e, phi = whiten_ar1(y)
    valid = np.isfinite(y)
    valid[1:] &= np.isfinite(y[:-1])
    return FaultScan(e, phi, local_scale(e, scale_window, valid))


def trapezoid(duration: int, ramp: int) -> np.ndarray:
    """Return the template ``r``: a ramp of ``ramp`` blocks up, a plateau, a ramp down.

    ``duration`` from start of the rise to start of the fall (blocks). Length ``duration + ramp + 1``; its first value
    is 0 for ramps.
    """
    up = np.arange(1, ramp + 1) / (ramp + 1) if ramp else np.zeros(0)
    plateau = np.ones(max(duration - ramp, 1))
    return np.concatenate([up, plateau, up[::-1]])


def _whitened_template(r: np.ndarray, phi: float) -> np.ndarray:
    """``w = r - phi r(-1)`` over the template's support and one block after it."""
    rr = np.concatenate([r, [0.0]])
    w = rr.copy()
    w[1:] -= phi * rr[:-1]
    return w


def scan_boxes(scan: FaultScan, durations: np.ndarray, ramps: np.ndarray) -> tuple[np.ndarray, ...]:
    """Return the statistic of every (duration, ramp, start): ``z``, the amplitude and the template lengths.

    Returns
    -------
    z, amplitude : numpy.ndarray
        ``(n_durations, n_ramps, n_blocks)``; NaN where the box would run past the record.
    length : numpy.ndarray
        ``(n_durations, n_ramps)``: blocks each template spans.
    calib : numpy.ndarray
        ``(n_durations, n_ramps)``: the self-calibration each template's ``z`` was divided by.
    """
    from scipy.signal import oaconvolve

    e, s = scan.e, scan.scale
    n = e.size
    z = np.full((len(durations), len(ramps), n), np.nan)
    amp = np.full_like(z, np.nan)
    length = np.zeros((len(durations), len(ramps)), dtype=int)
    calib = np.ones((len(durations), len(ramps)))
    for i, d in enumerate(durations):
        for j, r in enumerate(ramps):
            w = _whitened_template(trapezoid(int(d), int(r)), scan.phi)
            L = w.size
            length[i, j] = L
            if L > n:
                continue
            we = oaconvolve(e, w[::-1], mode="valid")  # we[a] = sum_k w[k] e[a + k]
            ww = float(w @ w)
            centre = np.minimum(np.arange(we.size) + L // 2, n - 1)
            zz = we / (s[centre] * np.sqrt(ww))
            # self-calibration: block means are AR(1) only approximately (a FOGM averaged over a block, plus
            # white noise), which leaves long templates' outputs overdispersed; their robust scale over all
            # starts (a storm holds few of them) restores unit variance under the null
            c = 1.4826 * float(np.median(np.abs(zz - np.median(zz))))
            # never below 1: a record mostly of gaps (whitened to zero) would otherwise scale z up without bound
            calib[i, j] = max(c, 1.0) if zz.size >= 8 * L else 1.0
            z[i, j, : we.size] = zz / calib[i, j]
            amp[i, j, : we.size] = we / ww
    return z, amp, length, calib


def detect_boxes(
    y: np.ndarray,
    durations: np.ndarray,
    ramps: np.ndarray,
    threshold: float,
    min_amplitude: float,
    scale_window: int,
    max_faults: int = 10,
    edge_threshold: float = 2.0,
) -> tuple[list[BoxFault], FaultScan]:
    """Box-shaped mean changes of the block means ``y`` (NaN: missing).

    :func:`scan_boxes`, then the best non-overlapping candidates with ``|z| >= threshold`` and ``|amplitude| >=
    min_amplitude``.

    Parameters
    ----------
    durations, ramps : numpy.ndarray
        The scan's plateau-plus-rise lengths and ramp lengths, in blocks.
    scale_window : int
        Blocks of :func:`local_scale`.
    edge_threshold : float
        Each edge's own statistic (:func:`edge_statistics`) must reach this
        too, in the step's direction: what tells a storm from a slow excursion.
    """
    scan = fault_scan(y, scale_window)
    if not np.any(scan.e):
        return [], scan
    args = (np.asarray(durations), np.asarray(ramps), threshold, min_amplitude, max_faults, edge_threshold)
    faults = _search(scan, *args)
    faults = [
        BoxFault(f.start, f.stop, f.ramp, f.amplitude, f.z, detection_delay(scan, f, threshold))
        for f in sorted(faults, key=lambda f: f.start)
    ]
    return faults, scan


def _search(
    scan: FaultScan,
    durations: np.ndarray,
    ramps: np.ndarray,
    threshold: float,
    min_amplitude: float,
    max_faults: int,
    edge_threshold: float,
) -> list[BoxFault]:
    """Return the best non-overlapping candidates of one scan (see :func:`detect_boxes`)."""
    z, amp, length, calib = scan_boxes(scan, np.asarray(durations), np.asarray(ramps))
    ok = np.isfinite(z) & (np.abs(z) >= threshold) & (np.abs(amp) >= min_amplitude)
    score = np.where(ok, np.abs(z), -np.inf)
    faults = []
    while len(faults) < max_faults:
        k = int(np.argmax(score))
        if not np.isfinite(score.flat[k]):
            break
        i, j, a = np.unravel_index(k, score.shape)
        L = int(length[i, j])
        lo_d = int(durations[i - 1]) if i > 0 else max(int(durations[i]) // 2, 1)
        hi_d = int(durations[i + 1]) if i + 1 < len(durations) else int(durations[i])
        cand = _refine(scan, int(a), lo_d, hi_d, np.asarray(ramps), L, calib[i])
        ok_cand = abs(cand.z) >= threshold and abs(cand.amplitude) >= min_amplitude  # after the refinement too
        if ok_cand and min(edge_statistics(scan, cand)) >= edge_threshold:
            faults.append(cand)
        # drop every candidate overlapping the one taken
        for ii in range(score.shape[0]):
            for jj in range(score.shape[1]):
                Lc = int(length[ii, jj])
                lo = max(0, int(a) - Lc + 1)
                score[ii, jj, lo : a + L] = -np.inf
    return faults


def _refine(scan: FaultScan, a0: int, lo_d: int, hi_d: int, ramps: np.ndarray, L0: int, calib: np.ndarray) -> BoxFault:
    """Return the best (start, duration, ramp) on the block grid around a coarse candidate.

    Every duration between the neighbours of the coarse one, starts within a quarter of its length, every ramp; each
    ramp's statistic calibrated as the coarse template's (``calib``, per ramp).
    """
    e, s = scan.e, scan.scale
    n = e.size
    best = None
    span = max(L0 // 4, 2)
    for r, c in zip(ramps, calib):
        for d in range(lo_d, hi_d + 1):
            w = _whitened_template(trapezoid(d, int(r)), scan.phi)
            L = w.size
            for a in range(max(0, a0 - span), min(n - L, a0 + span) + 1):
                we = float(w @ e[a : a + L])
                raw = we / (s[min(a + L // 2, n - 1)] * np.sqrt(float(w @ w)))
                # the template is chosen by the likelihood (raw statistic), the decision uses the calibrated one
                if best is None or abs(raw) > abs(best[0]):
                    best = (raw, a, L, int(r), we / float(w @ w), raw / c)
    _, a, L, r, A, zz = best
    return BoxFault(a, a + L - 1, r, A, zz)


def edge_statistics(scan: FaultScan, fault: BoxFault) -> tuple[float, float]:
    """Return the statistic of each edge alone (its ramp and the block after, in the step's direction).

    A storm's edges stand far above the noise's increments; a slow excursion
    of correlated (or 1/f) noise that a box happens to fit has no such edges.
    """
    d = fault.stop - fault.start - fault.ramp
    w = _whitened_template(trapezoid(d, fault.ramp), scan.phi)
    e = scan.e[fault.start : fault.start + w.size]
    sign = np.sign(fault.amplitude) or 1.0
    k = fault.ramp + 1
    out = []
    for lo, hi in ((0, k), (d, min(d + k, w.size))):
        ww = w[lo:hi]
        den = scan.scale[min(fault.start + lo, scan.e.size - 1)] * np.sqrt(float(ww @ ww))
        out.append(float(sign * (ww @ e[lo:hi]) / den) if den > 0 else 0.0)
    return out[0], out[1]


def detection_delay(scan: FaultScan, fault: BoxFault, threshold: float) -> float:
    """Blocks from a fault's start until its rising edge and plateau, seen only up to then, reach ``threshold``.

    The one-sided statistic at block ``t`` is ``sum_{k<=t} w[k] e[k] / (s
    sqrt(sum_{k<=t} w[k]**2))`` for the fault's rising template (its start
    known, its end not yet): what a monitor running with the filter would
    compute. NaN when it never reaches the threshold before the fault ends.
    """
    r = trapezoid(fault.stop - fault.start, fault.ramp)
    w = _whitened_template(r, scan.phi)[: fault.stop - fault.start]
    seg = scan.e[fault.start : fault.start + w.size]
    w = w[: seg.size]
    sign = np.sign(fault.amplitude) or 1.0
    num = np.cumsum(w * seg) * sign
    den = scan.scale[fault.start] * np.sqrt(np.cumsum(w**2))
    with np.errstate(invalid="ignore", divide="ignore"):
        zt = np.where(den > 0, num / den, 0.0)
    hit = np.flatnonzero(zt >= threshold)
    return float(hit[0] + 1) if hit.size else float("nan")
