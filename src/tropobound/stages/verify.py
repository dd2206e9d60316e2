"""The guarantee on the user's data: the example filters against every segment (rule verify, guarantee)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache, partial

import numpy as np
import pandas as pd
import xarray as xr

from tropobound.noise.bias import bias_bounds
from tropobound.noise.kalman.riccati import RATIO_TOLERANCE
from tropobound.noise.models import NoiseModel, model_components
from tropobound.stages.parallel import fan_out

__all__ = [
    "FILTERS",
    "SUMMARY_COLUMNS",
    "FilterDesign",
    "design_filters",
    "segment_checks",
    "envelope_checks",
    "summarise",
    "verify_fleet",
    "reduce_checks",
    "fleet_bias",
    "compare_models",
]

#: Columns of ``verify/summary.csv`` (and of each batch's part).
SUMMARY_COLUMNS = [
    "station",
    "segment",
    "filter",
    "output",
    "predicted_m2",
    "actual_m2",
    "ratio",
    "tropo_ratio",
    "actual_mean_kept_m2",
    "predicted_with_bias_m2",
    "ratio_mean_kept",
    "ratio_with_bias",
]

#: The example filters of the check (:func:`tropobound.noise.kalman.gnss_example`): static and INS-aided.
FILTERS = ("gnss", "gnss_ins")


def _taps(ex, K: np.ndarray, tol: float = 1e-10, cap: int = 50000) -> int:
    """Length of the error's impulse response kept: its slowest mode decayed to ``tol``.

    With several tropospheric states (a random walk) the slowest mode of the
    filter barely reaches the checked errors, so the response is cut where
    its tail holds less than ``tol**1.2`` of its energy instead.
    """
    A = (np.eye(ex.design.n) - K @ ex.design.H) @ ex.design.F
    rho = float(np.max(np.abs(np.linalg.eigvals(A))))
    n = cap if rho >= 1 else int(min(cap, max(16, np.ceil(np.log(tol) / np.log(rho)))))
    if getattr(ex, "check", None) is None:
        return n
    from tropobound.noise.kalman import error_impulse_response

    e = (error_impulse_response(ex, K, n) ** 2).sum(axis=1)
    tail = np.cumsum(e[::-1])[::-1] / e.sum()
    return int(max(16, np.argmax(tail < tol**1.2) or n))


@dataclass(frozen=True)
class FilterDesign:
    """One example filter designed with the model: its steady state and the split of its prediction.

    ``P_tropo`` (Lyapunov) and ``P_rest`` (the exactly modelled rest) sum to
    the filter's predicted covariance in check coordinates; ``h`` is the
    error's impulse response to the zenith residual (Eq. 4, 10).
    """

    name: str
    example: object  # tropobound.noise.kalman.GNSSExample
    K: np.ndarray
    P_tropo: np.ndarray
    P_rest: np.ndarray
    h: np.ndarray


def design_filters(model: NoiseModel, dt: float, filters: tuple[str, ...] = FILTERS) -> list[FilterDesign]:
    """Return the example filters (:func:`tropobound.noise.kalman.gnss_example`) designed with ``model`` at ``dt``."""
    from tropobound.noise.kalman import error_impulse_response, gnss_example, steady_state, tropo_covariance

    out = []
    for name in filters:
        ex = gnss_example(model, dt, ins=(name == "gnss_ins"))
        K, _ = steady_state(ex.design)
        P_t, P_r = tropo_covariance(ex, K, model, dt)
        out.append(FilterDesign(name, ex, K, P_t, P_r, error_impulse_response(ex, K, _taps(ex, K))))
    return out


@lru_cache(maxsize=4)
def _series_drive(cache_dir: str | None):
    """:func:`~tropobound.noise.kalman.error_moments_from_series`, cached in ``cache_dir`` (once per process)."""
    from tropobound.cache import memoize
    from tropobound.noise.kalman import error_moments_from_series

    return memoize(error_moments_from_series, cache_dir)


def _drive(item: tuple[tuple[np.ndarray, ...], np.ndarray], cache_dir: str | None) -> list[tuple | None]:
    """Each filter's driven covariance for one segment, mean removed and mean kept (None: too short)."""
    hs, u = item
    return [None if r is None else (r[0], r[1]) for r in _series_drive(cache_dir)(hs, u, 12)]


def _rows(
    design: FilterDesign,
    station: str,
    segment: int,
    P_u: np.ndarray,
    P_tp: np.ndarray,
    P_kept: np.ndarray | None = None,
    bias_m: float | None = None,
) -> list[dict]:
    """Summary rows of one source (a segment's driven covariance, or the envelope's) for one filter.

    With ``P_kept`` (the error's second moment with the segment's mean kept)
    and ``bias_m``, also the check of the model alone on the biased residuals
    (``ratio_mean_kept``) and of the model plus the bias term
    (:func:`tropobound.noise.bias.bias_term`, ``ratio_with_bias``).
    """
    from tropobound.noise.bias import bias_term
    from tropobound.noise.kalman import bound_check

    P_pp = P_tp + design.P_rest
    P_act = P_u + design.P_rest
    _, d, ratio = bound_check(P_act, P_pp)
    _, _, tropo_ratio = bound_check(P_u, P_tp + 1e-12 * np.trace(P_tp) * np.eye(len(P_tp)))
    biased = P_kept is not None and bias_m is not None
    if biased:
        P_ak = P_kept + design.P_rest
        P_pb = P_pp + bias_term(design.h, bias_m)
        _, dk, ratio_k = bound_check(P_ak, P_pp)
        _, db, ratio_b = bound_check(P_ak, P_pb)
    rows = []
    for out, v in list(design.example.outputs.items()) + [("worst_combination", None)]:
        if v is None:
            pa, pp, r, tr = float(d @ P_act @ d), float(d @ P_pp @ d), float(ratio), float(tropo_ratio)
        else:
            pa, pp = float(v @ P_act @ v), float(v @ P_pp @ v)
            r, tr = pa / pp, float(v @ P_u @ v) / float(v @ P_tp @ v)
        extra = dict.fromkeys(SUMMARY_COLUMNS[8:], np.nan)
        if biased:
            if v is None:  # the worst combination with the mean kept, against the prediction plus the bias term
                extra = {
                    "actual_mean_kept_m2": float(db @ P_ak @ db),
                    "predicted_with_bias_m2": float(db @ P_pb @ db),
                    "ratio_mean_kept": float(ratio_k),
                    "ratio_with_bias": float(ratio_b),
                }
            else:
                ak, pb = float(v @ P_ak @ v), float(v @ P_pb @ v)
                extra = {
                    "actual_mean_kept_m2": ak,
                    "predicted_with_bias_m2": pb,
                    "ratio_mean_kept": ak / pp,
                    "ratio_with_bias": ak / pb,
                }
        rows.append(
            {
                "station": station,
                "segment": segment,
                "filter": design.name,
                "output": out,
                "predicted_m2": pp,
                "actual_m2": pa,
                "ratio": r,
                "tropo_ratio": tr,
                **extra,
            }
        )
    return rows


def segment_checks(
    residuals: xr.Dataset,
    segments: pd.DataFrame,
    designs: list[FilterDesign],
    threads: int = 1,
    cache_dir: str | None = None,
    scheduler: str | None = None,
    bias_m: float | None = None,
) -> pd.DataFrame:
    """Return the check for every non-fault segment of ``segments`` (one batch, or the fleet).

    Each segment's measured residuals (its epochs on the grid of
    ``residuals``, ``first_index`` and ``n_samples``; fault epochs of its
    station masked) drive each filter's error; the sample covariance is the
    actual tropospheric contribution, compared with ``P_tropo``. The drives
    run on the Dask scheduler (:func:`~tropobound.stages.parallel.fan_out`);
    with ``cache_dir`` a drive whose filter and samples are unchanged is read
    back from :mod:`tropobound.cache`. Each segment also drives the filters
    with its mean kept; with ``bias_m`` (the fleet's bias bound, m,
    :func:`tropobound.noise.bias.bias_bounds`) that second moment is checked
    against the model alone and against the model plus the bias term.

    Returns
    -------
    pandas.DataFrame
        The summary rows (see :func:`verify_fleet`) of these segments.
    """
    x = residuals["residual"].values
    index = {str(s): i for i, s in enumerate(residuals["station"].values)}
    faults = segments[segments["category"] == "fault"]
    series = []
    for _, seg in segments[segments["in_envelope"]].iterrows():
        i = index[str(seg["station"])]
        a = int(seg["first_index"])
        b = a + int(seg["n_samples"])
        u = x[i, a:b].copy()
        for _, fl in faults[faults["station"] == seg["station"]].iterrows():
            fa = int(fl["first_index"])
            u[max(fa - a, 0) : max(fa + int(fl["n_samples"]) - a, 0)] = np.nan
        series.append((str(seg["station"]), int(seg["segment"]), u))
    hs = tuple(design.h for design in designs)
    covs = fan_out(partial(_drive, cache_dir=cache_dir), [(hs, u) for *_, u in series], threads, scheduler)
    rows = []
    for k, design in enumerate(designs):
        for (station, segment, _), P_u in zip(series, covs):
            if P_u[k] is not None:
                rows += _rows(design, station, segment, P_u[k][0], design.P_tropo, P_u[k][1], bias_m)
    return pd.DataFrame(rows, columns=SUMMARY_COLUMNS)


def _envelope_quadratures(
    design: FilterDesign, env: xr.Dataset, model: NoiseModel, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Return the tropospheric error covariance by Eq. 4 (one quadrature) for the model's PSD and for the envelope."""
    from tropobound.noise.kalman import error_covariance_from_psd

    f = env["frequency"].values
    S_env = np.maximum(env["envelope"].values, 0.0)
    S = model.sampled_psd(f, dt)
    # a random walk's PSD is infinite at 0 Hz, where the filter's |H|^2 vanishes: that node takes the
    # envelope's value, so the model still lies above the envelope node by node (the carry-over stays exact)
    S = np.where(np.isfinite(S), S, S_env)
    return (
        error_covariance_from_psd(design.h, f, S, dt),
        error_covariance_from_psd(design.h, f, S_env, dt),
    )


def envelope_checks(
    env: xr.Dataset, designs: list[FilterDesign], model: NoiseModel, dt: float
) -> tuple[pd.DataFrame, float]:
    """Return the check with the envelope as the residual's PSD (Eq. 4), and the quadrature's error.

    Envelope and model go through the same quadrature of Eq. 4, so that
    ``S_env <= S_model`` on the grid carries over exactly; the quadrature's
    own relative error against the Lyapunov solution is returned.
    """
    rows, quad_err = [], 0.0
    for design in designs:
        P_t_quad, P_env = _envelope_quadratures(design, env, model, dt)
        quad_err = max(quad_err, float(np.max(np.abs(np.diag(P_t_quad) / np.diag(design.P_tropo) - 1))))
        rows += _rows(design, "envelope", -1, P_env, P_t_quad)
    return pd.DataFrame(rows, columns=SUMMARY_COLUMNS), quad_err


def _bias_record(summary: pd.DataFrame, bias: dict) -> dict:
    """``verify.json``'s ``bias``: the bounds, and the checks with the segments' means kept."""
    where = ("station", "segment", "filter", "output")
    seg = summary[summary["segment"] >= 0].dropna(subset=["ratio_with_bias"])
    out = {**bias, "bias_term_m": bias.get("segment_mean_m")}
    if seg.empty:
        return out
    wk = seg.loc[seg["ratio_mean_kept"].idxmax()]
    wb = seg.loc[seg["ratio_with_bias"].idxmax()]
    return {
        **out,
        "model_alone": {
            "worst_ratio": float(wk["ratio_mean_kept"]),
            "holds": bool(wk["ratio_mean_kept"] <= 1.0 + RATIO_TOLERANCE),
            "where": {k: (int(wk[k]) if k == "segment" else str(wk[k])) for k in where},
        },
        "model_plus_bias_term": {
            "worst_ratio": float(wb["ratio_with_bias"]),
            "holds": bool(wb["ratio_with_bias"] <= 1.0 + RATIO_TOLERANCE),
            "where": {k: (int(wb[k]) if k == "segment" else str(wb[k])) for k in where},
        },
        "method": "each segment drives the filters with its mean kept (the error's sample second moment), "
        "compared with the model's prediction alone and with the prediction plus b^2 H(0) H(0)^T, "
        "b the fleet's largest |segment mean| (noise.bias); the FOGM itself is zero-mean",
    }


def summarise(
    summary: pd.DataFrame, n_in_envelope: int, model: NoiseModel, dt: float, quad_err: float, bias: dict | None = None
) -> dict:
    """Return the ``verify.json`` record of a summary: the worst ratio and where, whether the bound held.

    ``bias`` (the fit record's bias bounds, :func:`tropobound.noise.bias.bias_bounds`)
    adds the checks with the means kept (``bias``).
    """
    w = summary.loc[summary["ratio"].idxmax()]
    wt = summary.loc[summary["tropo_ratio"].idxmax()]
    where = ("station", "segment", "filter", "output")
    return {
        **({"bias": _bias_record(summary, bias)} if bias is not None else {}),
        "worst_ratio": float(w["ratio"]),
        "holds": bool(w["ratio"] <= 1.0 + RATIO_TOLERANCE),
        "ratio_tolerance": RATIO_TOLERANCE,
        "envelope_quadrature_relative_error": quad_err,
        "where": {k: (int(w[k]) if k == "segment" else str(w[k])) for k in where},
        "worst_tropo_ratio": float(wt["tropo_ratio"]),
        "worst_tropo_where": {k: (int(wt[k]) if k == "segment" else str(wt[k])) for k in where},
        "n_segments_checked": int(summary[summary["segment"] >= 0].groupby(["station", "segment"]).ngroups),
        "n_segments_in_envelope": int(n_in_envelope),
        "model": {"components": model_components(model), "sample_interval_s": dt},
        "method": "steady-state filters; segment: sample covariance of the error driven by the measured residuals "
        "(gaps up to 1 h bridged, transient dropped); envelope: Eq. 4 transfer-function integral",
    }


def verify_fleet(
    residuals: xr.Dataset,
    segments: pd.DataFrame,
    env: xr.Dataset,
    model: NoiseModel,
    dt: float,
    filters: tuple[str, ...] = FILTERS,
    threads: int = 1,
    cache_dir: str | None = None,
    scheduler: str | None = None,
) -> tuple[pd.DataFrame, dict]:
    """Return the guarantee on the user's data: the example filters against every non-fault segment and the envelope.

    For each filter (:func:`tropobound.noise.kalman.gnss_example`, static and
    INS-aided) designed with the fleet model (a FOGM, or FOGM + white whose
    white part is measurement noise), the steady-state predicted
    covariance ``P_pred = P_tropo + P_rest`` (the filter's own, with the
    tropospheric state compared with the whole residual:
    :func:`~tropobound.noise.kalman.check_coordinates`) is compared with the
    actual one, ``P_act = P_tropo,actual + P_rest`` (the clock, position and
    ranging noise are modelled exactly, so ``P_rest`` is common), where
    ``P_tropo,actual`` is, for each non-fault segment, the sample covariance
    of the filter error driven by the segment's measured residuals
    (:func:`segment_checks`), and for the envelope the transfer-function
    integral of Eq. 4 with the envelope as PSD (:func:`envelope_checks`).
    The workflow runs :func:`segment_checks` per batch (rule
    ``verify_batch``) and reduces with :func:`summarise` (rule ``verify``);
    this function is the same on one machine.

    Parameters
    ----------
    residuals : xarray.Dataset
        Validated residuals (m) on ``station, time``.
    segments : pandas.DataFrame
        The segment table (``segments.csv``): ``station``, ``segment``,
        ``category``, ``in_envelope`` and the segment's epochs on the grid of
        ``residuals``, ``first_index`` and ``n_samples``; fault rows mask
        their epochs out of the segments they overlap.
    env : xarray.Dataset
        The fleet envelope (``envelope`` on ``frequency``, Hz; m^2/Hz two-sided).
    model : NoiseModel
        The bound the filters are designed with
        (:func:`~tropobound.noise.models.model_from_components` of the model
        record's ``components``).
    dt : float
        Sample interval, s.

    Returns
    -------
    summary : pandas.DataFrame
        One row per (filter, source, output): ``station``, ``segment`` (-1
        for the envelope), ``filter``, ``output`` (the named states and
        ``worst_combination``), ``predicted_m2``, ``actual_m2``, ``ratio`` and
        ``tropo_ratio`` (the tropospheric contribution alone).
    record : dict
        ``worst_ratio`` and where it occurred, ``holds``, ``worst_tropo_ratio``.
    """
    designs = design_filters(model, dt, filters)
    bias = fleet_bias(segments)
    bias_m = None if bias is None else bias["segment_mean_m"]
    seg_rows = segment_checks(residuals, segments, designs, threads, cache_dir, scheduler, bias_m)
    return reduce_checks(env, model, dt, designs, [seg_rows], int(segments["in_envelope"].sum()), bias)


def fleet_bias(segments: pd.DataFrame) -> dict | None:
    """Return the fleet's bias bounds (:func:`~tropobound.noise.bias.bias_bounds`), None without window means.

    The segment table needs the window means the bounds take; without them the check has no bias term.
    """
    return bias_bounds(segments)[0] if "max_abs_window_mean_m" in segments else None


def reduce_checks(
    env: xr.Dataset,
    model: NoiseModel,
    dt: float,
    designs: list[FilterDesign],
    batches: Sequence[pd.DataFrame],
    n_segments: int,
    bias: dict | None,
) -> tuple[pd.DataFrame, dict]:
    """Return the envelope's check (Eq. 4) beside the batches' segment checks, and the record (rule ``verify``).

    ``batches`` are :func:`segment_checks`' rows (rule ``verify_batch``'s files, or one frame in memory);
    ``bias`` the model record's ``bias`` (:func:`~tropobound.noise.bias.bias_bounds`). Returns the summary
    table and :func:`summarise`'s record.
    """
    env_rows, quad_err = envelope_checks(env, designs, model, dt)
    summary = pd.concat([env_rows, *batches], ignore_index=True)
    return summary, summarise(summary, n_segments, model, dt, quad_err, bias)


def compare_models(
    models: dict[str, NoiseModel],
    env: xr.Dataset,
    dt: float,
    filters: tuple[str, ...] = FILTERS,
    designs: dict[str, list[FilterDesign]] | None = None,
) -> pd.DataFrame:
    """Return the example filters designed with each candidate bound: predicted variances, and the envelope's check.

    For each model and filter, the steady-state predicted variance of every
    named output (``P_tropo + P_rest`` in check coordinates, as in
    :func:`verify_fleet`) and the actual variance with the envelope as the
    residual's PSD (Eq. 4, the same quadrature for model and envelope), so a
    designer sees what a tighter model buys and that each still bounds.
    ``designs`` are filters already designed for some of the models
    (:func:`design_filters`), not designed again.

    Returns
    -------
    pandas.DataFrame
        ``model``, ``filter``, ``output``, ``predicted_m2``,
        ``envelope_actual_m2``, ``ratio``, ``predicted_sd_m``.
    """
    rows = []
    for kind, model in models.items():
        for d in (designs or {}).get(kind) or design_filters(model, dt, filters):
            P_tq, P_env = _envelope_quadratures(d, env, model, dt)
            for out, v in d.example.outputs.items():
                pp = float(v @ (d.P_tropo + d.P_rest) @ v)
                pa, pq = float(v @ (P_env + d.P_rest) @ v), float(v @ (P_tq + d.P_rest) @ v)
                rows.append(
                    {
                        "model": kind,
                        "filter": d.name,
                        "output": out,
                        "predicted_m2": pp,
                        "envelope_actual_m2": pa,
                        "ratio": pa / pq,
                        "predicted_sd_m": float(np.sqrt(pp)),
                    }
                )
    return pd.DataFrame(rows)
