"""Classification of error series (paper, Section 3, Figure 1, Appendix A).

Each segment of a station falls in one category of the paper's Figure 1:

``wss``
    wide-sense stationary: no significant change of variance with time;
``slow``
    nonstationary with a slowly varying ACF: Eq. 3 holds,
    ``|dR/dt| << |dR/dtau|``;
``unstable``
    unstable with a time-invariant PSD (1/f^n noise, Section 5.2): the ACF
    does not decay, the PSD keeps rising toward 0 Hz; bounded from
    periodograms, not from ACFs;
``fault``
    rapidly varying, time-varying PSD: Eq. 3 fails (Appendix A), e.g. a
    storm's mean step. Detected, excluded from the stochastic model and
    recorded.

All thresholds are in :class:`ClassifyParams`, with the reason for each
default.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from tropobound.config_types import ClassificationSection
from tropobound.segmentation.changepoints import changepoints, window_samples
from tropobound.segmentation.faults import BoxFault, detect_boxes, detection_delay, fault_scan, robust_lag1

__all__ = [
    "DAY",
    "ClassifyParams",
    "Fault",
    "block_means",
    "detect_faults",
    "monitor_delays",
    "spectral_shape",
    "log_fogm_white",
    "log_power_white",
    "variance_trend",
    "classify_segment",
]

DAY = 86400.0


#: The classification parameters: the ``classification`` section of the configuration, typed
#: (:class:`tropobound.config_types.ClassificationSection`, with each threshold's reason).
ClassifyParams = ClassificationSection


@dataclass(frozen=True)
class Fault:
    """A detected fault: sample indices ``[start, stop)`` and the mean shift, m."""

    start: int
    stop: int
    step_m: float
    z: float  # the matched filter's statistic: normal (0, 1) without a fault
    delay_s: float = float("nan")  # real-time detection delay from the start (NaN: not within the fault)
    ramp_s: float = 0.0  # ramp of the template that fits best


def block_means(x: np.ndarray, block: int, min_fraction: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Means of consecutive blocks of ``block`` samples (NaN-aware).

    Returns
    -------
    means : numpy.ndarray
        NaN where fewer than ``min_fraction`` of a block's samples are valid.
    counts : numpy.ndarray
        Valid samples per block.
    """
    n = x.size // block * block
    xb = x[:n].reshape(-1, block)
    valid = np.isfinite(xb)
    cnt = valid.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        m = np.where(valid, xb, 0.0).sum(axis=1) / cnt
    m[cnt < min_fraction * block] = np.nan
    return m, cnt


#: Ramp lengths (s) of the fault scan's templates: sharp steps to half-day onsets (Appendix A's event: hours).
FAULT_RAMPS_S = (0.0, 3 * 3600.0, 6 * 3600.0, 12 * 3600.0)

#: Durations of the fault scan, log-spaced from a day to ``fault_max_duration_s``.
FAULT_N_DURATIONS = 24

#: Window of the local noise scale of the fault statistic: long enough that a storm's plateau (a week,
#: weakly whitened at a short-tau station) is a small minority of it, short enough to follow the seasons.
FAULT_SCALE_WINDOW_S = 90 * DAY


def detect_faults(x: np.ndarray, dt: float, params: ClassifyParams = ClassificationSection()) -> list[Fault]:
    """Find the storm-like mean shifts (Appendix A) by ``params.fault_method``.

    ``changepoint`` (the default: a penalised change-point search on 6 h block means) or ``glr`` (the matched
    filter of a box-shaped mean change, :mod:`tropobound.segmentation.faults`, whose power
    ``benchmarks/fault_power.py`` measures).

    Parameters
    ----------
    x : numpy.ndarray
        Residuals, m, NaN for missing epochs.
    dt : float
        Sample interval, s.
    params : ClassifyParams

    Returns
    -------
    list of Fault
        In time order, with sample indices into ``x``.
    """
    if params.fault_method == "glr":
        return _detect_faults_glr(x, dt, params)
    if params.fault_method == "changepoint":
        return _detect_faults_changepoint(x, dt, params)
    raise ValueError(f"unknown classification.fault_method {params.fault_method!r}: changepoint or glr")


def _robust_sd(v: np.ndarray) -> float:
    v = v[np.isfinite(v)]
    return float(1.4826 * np.median(np.abs(v - np.median(v)))) if v.size else float("nan")


def _detect_faults_changepoint(x: np.ndarray, dt: float, params: ClassifyParams) -> list[Fault]:
    """Step-like mean shifts (Appendix A) by penalised change-point search on block means.

    The block means ``y`` of :attr:`ClassifyParams.fault_block_s` are
    searched for changes in mean with PELT (``ruptures.KernelCPD`` with a
    linear kernel, i.e. the least-squares cost; by windows of a year,
    :func:`tropobound.segmentation.changepoints.changepoints`) and a BIC penalty
    ``2 sigma_LR**2 ln n`` per change point, where ``sigma_LR**2`` is the
    long-run variance of ``y`` under an AR(1) model (``sigma_u**2 /
    (1 - phi)**2``): correlated noise makes an i.i.d. penalty far too
    permissive. Both ``phi``
    (:func:`tropobound.segmentation.faults.robust_lag1`) and the innovation
    scale are taken robustly, so the storm itself does not inflate them: in a
    90-day record a week's storm pulls an ordinary lag-1 estimate toward 1 and
    the long-run variance with it. An interval between change points is a
    fault when its mean departs from the station's baseline (the
    length-weighted median of the interval means) by at least
    ``fault_min_step_m`` and by ``fault_k_sigma`` standard deviations of an
    interval mean, and lasts at most ``fault_max_duration_s``. Each fault gets
    the delay of a real-time monitor (:func:`monitor_delays`).

    Arguments and result as :func:`detect_faults`.
    """
    block = max(int(round(params.fault_block_s / dt)), 1)
    y, _ = block_means(x, block)
    keep = np.flatnonzero(np.isfinite(y))
    if keep.size < 10:
        return []
    yk = y[keep]
    phi = float(np.clip(robust_lag1(yk[1:] - np.median(yk), yk[:-1] - np.median(yk)), 0.0, 0.999))
    u = yk[1:] - phi * yk[:-1]
    s_lr2 = _robust_sd(u) ** 2 / (1 - phi) ** 2
    if not s_lr2 > 0:
        return []
    n = yk.size
    pen = 2.0 * s_lr2 * np.log(n)
    bkps = changepoints(yk, 2, pen, window_samples(block * dt))
    edges = [0] + [int(b) for b in bkps]
    means = np.array([yk[a:b].mean() for a, b in zip(edges[:-1], edges[1:])])
    lengths = np.diff(edges)
    order = np.argsort(means)
    cum = np.cumsum(lengths[order])
    baseline = float(means[order][np.searchsorted(cum, cum[-1] / 2)])
    faults = []
    for (a, b), m in zip(zip(edges[:-1], edges[1:]), means):
        start, stop = int(keep[a]) * block, (int(keep[b - 1]) + 1) * block
        step = float(m - baseline)
        # sd of the mean of (b - a) correlated block means ~ sigma_LR / sqrt(b - a)
        z = abs(step) / np.sqrt(s_lr2 / (b - a))
        if (
            abs(step) >= params.fault_min_step_m
            and z >= params.fault_k_sigma
            and (stop - start) * dt <= params.fault_max_duration_s
        ):
            faults.append(Fault(start, min(stop, x.size), step, float(z)))
    return monitor_delays(x, dt, faults, params)


def monitor_delays(x: np.ndarray, dt: float, faults: list[Fault], params: ClassifyParams) -> list[Fault]:
    """``faults`` with ``delay_s``.

    How long after its start a real-time monitor, seeing only past data, would alarm on each
    (:func:`tropobound.segmentation.faults.detection_delay` of a sharp box with the fault's start, end and step, on the
    whitened ``fault_glr_block_s`` block means, at ``fault_glr_threshold``). NaN when the monitor would not alarm before
    the fault ends.
    """
    if not faults:
        return faults
    block, y, scale_window = _glr_blocks(x, dt, params)
    scan = fault_scan(y, scale_window)
    out = []
    for f in faults:
        a, b = f.start // block, min(-(-f.stop // block), y.size)
        box = BoxFault(a, b, 0, f.step_m, f.z)
        out.append(replace(f, delay_s=detection_delay(scan, box, params.fault_glr_threshold) * block * dt))
    return out


def _glr_blocks(x: np.ndarray, dt: float, params: ClassifyParams) -> tuple[int, np.ndarray, int]:
    """Return the GLR's blocks.

    Samples per block (``fault_glr_block_s``), the block means, and the local noise scale's window in blocks
    (:data:`FAULT_SCALE_WINDOW_S`).
    """
    block = max(int(round(params.fault_glr_block_s / dt)), 1)
    y, _ = block_means(x, block)
    return block, y, int(round(FAULT_SCALE_WINDOW_S / (block * dt)))


def _detect_faults_glr(x: np.ndarray, dt: float, params: ClassifyParams) -> list[Fault]:
    """Storm-like mean changes (Appendix A): the GLR of a box-shaped mean change in AR(1) noise.

    The block means (``fault_glr_block_s``) are whitened as AR(1) noise with a
    lag-1 coefficient robust to the storm itself, and scanned with
    trapezoid templates (ramps :data:`FAULT_RAMPS_S`, durations from a day to
    ``fault_max_duration_s``) by :func:`tropobound.segmentation.faults.detect_boxes`:
    a fault is a candidate whose statistic ``|z|`` (normal without a fault)
    reaches ``fault_glr_threshold`` and whose estimated step reaches
    ``fault_min_step_m``; its real-time detection delay is recorded.
    ``benchmarks/fault_power.py`` measures the detector's power and false alarms.


    Arguments and result as :func:`detect_faults`.
    """
    block, y, scale_window = _glr_blocks(x, dt, params)
    if np.isfinite(y).sum() < 10:
        return []
    bdt = block * dt
    durations = np.unique(np.round(np.geomspace(DAY, params.fault_max_duration_s, FAULT_N_DURATIONS) / bdt))
    ramps = np.unique(np.round(np.asarray(FAULT_RAMPS_S) / bdt))
    found, _ = detect_boxes(
        y,
        durations.astype(int),
        ramps.astype(int),
        params.fault_glr_threshold,
        params.fault_min_step_m,
        scale_window,
        edge_threshold=params.fault_edge_k_sigma,
    )
    return [
        Fault(f.start * block, min(f.stop * block, x.size), f.amplitude, f.z, f.delay * bdt, f.ramp * bdt)
        for f in found
    ]


def log_fogm_white(theta: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``ln(2 s2 tau / (1 + (2 pi f tau)**2) + W)`` and its Jacobian in ``theta = (ln s2, ln tau, ln W)``.

    ``s2`` in u**2, ``tau`` in s, ``W`` in u**2 Hz**-1, ``f`` in Hz. Returns
    the values ``(F,)`` and the Jacobian ``(F, 3)``.
    """
    x2 = (2 * np.pi * f * np.exp(theta[1])) ** 2
    p, white = 2 * np.exp(theta[0] + theta[1]) / (1 + x2), np.exp(theta[2])
    a, c = p / (p + white), white / (p + white)
    return np.log(p + white), np.column_stack([a, a * (1 - 2 * x2 / (1 + x2)), c])


def log_power_white(theta: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``ln(A f**-alpha + W)`` and its Jacobian in ``theta = (ln A, alpha, ln W)`` (``f`` in Hz)."""
    p, white = np.exp(theta[0]) * f ** (-theta[1]), np.exp(theta[2])
    a, c = p / (p + white), white / (p + white)
    return np.log(p + white), np.column_stack([a, -np.log(f) * a, c])


def spectral_shape(x: np.ndarray, dt: float) -> tuple[float, float]:
    """FOGM or power law: which shape the series' PSD has (the test for 1/f^n instability).

    The Welch PSD (segments of ``T/8``, Hann, half overlap; gaps zero-filled
    after removing the mean), averaged in 40 logarithmic frequency bins, is
    fitted in log space (``scipy.optimize.least_squares`` with analytic
    Jacobians, bins weighted by the square root of their count; Levenberg-Marquardt for the
    unbounded FOGM, the trust-region reflective method for the bounded power law) by two
    three-parameter models (:func:`log_fogm_white`, :func:`log_power_white`):

    * FOGM + white: ``2 s2 tau / (1 + (2 pi f tau)**2) + W`` (a plateau below
      ``1/(2 pi tau)``, ``f**-2`` above);
    * power law + white: ``A f**-alpha + W``, ``0.3 <= alpha <= 3`` (flicker
      ``alpha = 1``, random walk 2: no plateau).

    Returns
    -------
    alpha : float
        Fitted power-law exponent.
    cost_ratio : float
        Weighted residual sum of squares of the power law over that of the
        FOGM: well below 1 when the PSD has no plateau and no ``f**-2`` knee,
        i.e. the series is unstable (1/f^n); above 1 for a FOGM.
    """
    import scipy.signal as ss  # here: a job that only reads these parameters does not pay for scipy.signal
    from scipy.optimize import least_squares

    y = x - np.nanmean(x)
    y = np.where(np.isfinite(y), y, 0.0)
    f, p = ss.welch(y, fs=1.0 / dt, nperseg=max(y.size // 8, 16), detrend="constant")
    f, p = f[1:], p[1:]
    ok = p > 0
    f, p = f[ok], p[ok]
    if f.size < 8:
        return float("nan"), float("nan")
    idx = np.digitize(np.log(f), np.linspace(np.log(f[0]), np.log(f[-1]), 40))
    count = np.bincount(idx)
    full = count > 0
    lf = np.bincount(idx, np.log(f))[full] / count[full]
    lp = np.bincount(idx, np.log(p))[full] / count[full]
    w = np.sqrt(count[full].astype(float))
    F = np.exp(lf)
    var = float(np.mean(y * y))

    def fit(model, x0, **kw):
        return least_squares(
            lambda th: (model(th, F)[0] - lp) * w, x0, jac=lambda th: model(th, F)[1] * w[:, None], **kw
        )

    # unbounded: Levenberg-Marquardt (MINPACK), the same minimum as the trust-region method at a fraction of its cost
    r1 = fit(log_fogm_white, [np.log(var), np.log(6 * 3600.0), np.log(1e-2 * var * dt)], method="lm")
    r2 = fit(
        log_power_white,
        [np.log(1e-6 * var), 1.0, np.log(1e-2 * var * dt)],
        bounds=([-np.inf, 0.3, -np.inf], [np.inf, 3.0, np.inf]),
    )
    return float(r2.x[1]), float(r2.cost / r1.cost) if r1.cost > 0 else float("inf")


def variance_trend(z: np.ndarray, t: np.ndarray) -> tuple[float, float]:
    """Least-squares slope of block log-variances ``z`` against time ``t`` (s), and its t-statistic.

    Returns
    -------
    slope : float
        ``d ln(variance)/dt``, 1/s.
    t_stat : float
        ``|slope| / se(slope)`` (0 with fewer than 3 blocks).
    """
    ok = np.isfinite(z)
    z, t = z[ok], t[ok]
    if z.size < 3:
        return 0.0, 0.0
    A = np.vstack([np.ones_like(t), t - t.mean()]).T
    coef, res, *_ = np.linalg.lstsq(A, z, rcond=None)
    resid = z - A @ coef
    s2 = float(resid @ resid) / max(z.size - 2, 1)
    se = np.sqrt(s2 / float(np.sum((t - t.mean()) ** 2)))
    return float(coef[1]), float(abs(coef[1]) / se) if se > 0 else 0.0


def classify_segment(
    dt: float,
    tau: float,
    z: np.ndarray,
    t: np.ndarray,
    station_shape: tuple[float, float] = (float("nan"), float("nan")),
    params: ClassifyParams = ClassificationSection(),
    max_lag_s: float = float("inf"),
) -> tuple[str, str, dict]:
    """Category of one segment (Figure 1) and the reason, with the statistics behind it.

    Parameters
    ----------
    dt : float
        Sample interval, s.
    tau : float
        The segment's correlation time, s (``inf`` when its ACF does not
        decay within the lag range ``max_lag_s``, which then stands in as a
        lower bound).
    z, t : numpy.ndarray
        Log mean squares of the segment's prewhitened series in sub-windows,
        and the sub-windows' centre times, s: the lag-0 sub-window ACFs,
        whose change with time is the left side of Eq. 3.
    station_shape : (float, float)
        :func:`spectral_shape` of the station's whole record (faults masked):
        ``(alpha, cost_ratio)``. Instability is a property of the process,
        decided on the whole record: a segment of ten correlation times is too
        short to tell a 1/f rise from a FOGM plateau.

    Returns
    -------
    category : str
    reason : str
    stats : dict
        ``plaw_alpha``, ``plaw_cost_ratio``, ``eq3_ratio`` (``tau |d ln R(0)/dt|``),
        ``trend_t``.
    """
    alpha, cost_ratio = station_shape
    rate, t_stat = variance_trend(z, t)
    # An ACF that does not decay within the lag range gives only a lower bound on tau.
    tau_eff = tau if np.isfinite(tau) else float(max_lag_s)
    ratio = float(tau_eff * abs(rate))
    stats = {"plaw_alpha": alpha, "plaw_cost_ratio": cost_ratio, "eq3_ratio": ratio, "trend_t": t_stat}
    if np.isfinite(cost_ratio) and cost_ratio < params.unstable_cost_ratio:
        return (
            "unstable",
            (
                f"the station's PSD is a power law f^-{alpha:.2f} without a FOGM plateau (fit "
                f"cost ratio {cost_ratio:.2g} < {params.unstable_cost_ratio}): 1/f^n noise, "
                "periodogram path (Section 5.2)"
            ),
            stats,
        )
    if t_stat < params.wss_trend_t:
        return "wss", f"no significant variance trend (t = {t_stat:.1f} < {params.wss_trend_t})", stats
    bound_note = "" if np.isfinite(tau) else " (tau taken as the lag range: the ACF does not decay within it)"
    if ratio < params.eq3_max_ratio:
        return (
            "slow",
            (
                f"variance trend significant (t = {t_stat:.1f}) but slow: Eq. 3 ratio "
                f"tau |d ln R/dt| = {ratio:.2g} < {params.eq3_max_ratio}{bound_note}"
            ),
            stats,
        )
    return (
        "fault",
        (
            f"Eq. 3 fails: tau |d ln R/dt| = {ratio:.2g} >= {params.eq3_max_ratio}{bound_note} "
            "(rapidly varying, time-varying PSD)"
        ),
        stats,
    )
