"""The monitor (rule monitor_check): new data tested against a deployed bound, which it never refits.

The new data goes through the fit's own validation, classification,
segmentation and PSD estimation (rule psd_batch); each segment is then
judged against the deployed model's sampled PSD:

- a **fault** or an **unstable** segment (Section 5.2, App. A) is reported as
  such, not judged against the FOGM bound;
- a segment shorter than ``MIN_CORRELATION_TIMES`` deployed correlation times
  is **too short** to judge (Section 5.1.1), never passed;
- any other segment **exceeds** when the lower confidence limit of its
  Eq. 13 estimate is above the bound at some frequency, and is **within**
  otherwise.

The test is family-wise per station: a station whose true PSD lies at or
below the bound everywhere raises an alarm with probability at most
``1 - confidence``. The station's error rate is split (Bonferroni) over its
judged segments and every frequency of the fit. Neighbouring estimates share
most of their data, which makes Bonferroni conservative; fewer tests (one per
bandwidth of the lag window) were measured too permissive, because the
chi-square law of :mod:`~tropobound.spectral.confidence` understates the
extreme upper tail of a lag-window estimate (``benchmarks/monitor.py``). The
estimate's quantity is the true PSD smoothed by the window's spectral window;
a smoothed PSD below the bound is what "follows the model" means here (the
fit's own convention).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np
import pandas as pd
import xarray as xr

from tropobound.errors import InputError
from tropobound.noise.models import model_from_components
from tropobound.spectral.confidence import lower_limit, segment_dof

__all__ = [
    "MIN_CORRELATION_TIMES",
    "VERDICTS",
    "read_deployed",
    "check_matches",
    "judge_station",
    "monitor_segments",
    "MonitorResult",
    "monitor_fleet",
    "stations_of_bundles",
    "exceedances",
    "monitor_summary",
    "verdict_message",
]

#: A segment must span this many of the deployed model's correlation times to be judged (Section 5.1.1).
MIN_CORRELATION_TIMES = 10.0

#: What a segment can be found to be.
VERDICTS = ("exceeds", "within", "too_short", "fault", "unstable")

#: Keys of a deployed model the monitor needs, with the setting each must match (None: no setting).
MODEL_KEYS = {
    "components": None,
    "sigma_m": None,
    "tau_s": None,
    "window_T1_s": "window.T1_s",
    "window_T2_s": "window.T2_s",
    "estimator": "psd.estimator",
    "psd_convention": None,
    "psd_units": None,
    "sample_interval_s": "the residuals' sample interval",
}


def read_deployed(path: str | os.PathLike) -> dict:
    """Return the deployed model record (a ``fleet_model.json``), checked for what the monitor reads.

    Raises
    ------
    tropobound.errors.InputError
        If the file is not JSON or lacks a key of :data:`MODEL_KEYS`.
    """
    try:
        model = json.loads(open(path, encoding="utf-8").read())
    except (OSError, ValueError) as exc:
        raise InputError(path, f"monitor.model: not a readable model JSON ({exc})") from None
    missing = [k for k in MODEL_KEYS if not isinstance(model, dict) or k not in model]
    if missing:
        raise InputError(path, f"monitor.model: not a tropobound fleet model (no {', '.join(missing)})")
    try:
        model_from_components(model["components"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(path, f"monitor.model: unreadable components ({exc})") from None
    return model


def check_matches(model: dict, path: str | os.PathLike, attrs: dict, units: str = "m") -> None:
    """Refuse a model whose window, estimator, convention, units or sample interval differ from the data's.

    ``attrs`` are a PSD bundle's attributes (``window_T1_s``, ``window_T2_s``,
    ``estimator``, ``psd_convention``, ``sample_interval_s``); ``units`` the
    residuals' (the model's PSD is in ``units``**2/Hz).
    """
    ours = {
        "window_T1_s": float(attrs["window_T1_s"]),
        "window_T2_s": float(attrs["window_T2_s"]),
        "estimator": str(attrs["estimator"]),
        "psd_convention": str(attrs["psd_convention"]),
        "psd_units": f"{units}2 Hz-1",
        "sample_interval_s": float(attrs["sample_interval_s"]),
    }
    for key, value in ours.items():
        theirs = model[key]
        same = math.isclose(float(theirs), value, rel_tol=1e-9) if isinstance(value, float) else theirs == value
        if not same:
            where = f" ({MODEL_KEYS[key]})" if MODEL_KEYS[key] else ""
            raise InputError(
                path,
                f"monitor.model: the deployed model's {key} is {theirs!r}, the monitored data's {value!r}{where}: "
                "a bound is only judged on estimates made as it was fitted",
            )


def _verdicts(ds: xr.Dataset, tau: float) -> np.ndarray:
    """Each segment's verdict before the test: fault, unstable, too_short, or "" (to be judged)."""
    dt = float(ds.attrs["sample_interval_s"])
    cat = ds["category"].values.astype(str)
    short = ds["n_samples"].values * dt < MIN_CORRELATION_TIMES * tau
    out = np.where(short, "too_short", "")
    out = np.where(cat == "unstable", "unstable", out)
    return np.where(cat == "fault", "fault", out).astype(object)


def judge_station(ds: xr.Dataset, model: dict, confidence: float) -> pd.DataFrame:
    """One row per segment of a station's PSD dataset: its verdict, worst frequency and excesses.

    Parameters
    ----------
    ds : xarray.Dataset
        A station of a PSD bundle (``psd``, ``n_pairs``, ``category``,
        ``n_samples`` on ``segment``).
    model : dict
        The deployed model record (:func:`read_deployed`).
    confidence : float
        ``monitor.confidence``: family-wise over the station's judged
        segments and frequencies (module docstring).

    Returns
    -------
    pandas.DataFrame
        ``station, segment, start, end, category, verdict, worst_frequency_hz,
        excess_db`` (the estimate over the bound there) ``, lower_excess_db``
        (its lower limit's; > 0 exceeds) and ``lower_confidence`` (the
        per-test level). Excesses are NaN for unjudged segments.
    """
    dt, T1, T2 = (float(ds.attrs[k]) for k in ("sample_interval_s", "window_T1_s", "window_T2_s"))
    f = ds["frequency"].values
    bound = model_from_components(model["components"]).sampled_psd(f, dt)
    verdict = _verdicts(ds, float(model["tau_s"]))
    judged = np.flatnonzero(verdict == "")
    n_tests = max(1, judged.size) * f.size
    level = 1.0 - (1.0 - confidence) / n_tests
    worst = np.full(verdict.size, np.nan)
    est_db = np.full(verdict.size, np.nan)
    low_db = np.full(verdict.size, np.nan)
    if judged.size:
        psd = ds["psd"].values[judged]
        _, dof = segment_dof(ds["n_pairs"].values[judged], f, dt, T1, T2)
        with np.errstate(divide="ignore", invalid="ignore"):
            low = 10 * np.log10(lower_limit(psd, dof, level) / bound)
            est = 10 * np.log10(psd / bound)
        k = np.nanargmax(np.where(np.isfinite(low), low, -np.inf), axis=1)
        rows = np.arange(judged.size)
        worst[judged], low_db[judged], est_db[judged] = f[k], low[rows, k], est[rows, k]
        verdict[judged] = np.where(low[rows, k] > 0, "exceeds", "within")
    return pd.DataFrame(
        {
            "station": str(ds["station"].values),
            "segment": ds["segment"].values.astype(int),
            "start": pd.to_datetime(ds["segment_start"].values),
            "end": pd.to_datetime(ds["segment_end"].values),
            "category": ds["category"].values.astype(str),
            "verdict": verdict.astype(str),
            "worst_frequency_hz": worst,
            "excess_db": est_db,
            "lower_excess_db": low_db,
            "lower_confidence": level,
        }
    )


def monitor_segments(stations: Iterable[xr.Dataset], model: dict, confidence: float) -> pd.DataFrame:
    """:func:`judge_station` of every station, one table (``segments.csv``)."""
    parts = [judge_station(ds, model, confidence) for ds in stations]
    if not parts:
        raise ValueError("no station to monitor")
    return pd.concat(parts, ignore_index=True)


@dataclass(frozen=True)
class MonitorResult:
    """What :func:`monitor_fleet` returns.

    Attributes
    ----------
    segments : pandas.DataFrame
        Every segment with its verdict (``monitor/segments.csv``, :func:`judge_station`).
    positions : pandas.DataFrame
        ``station, lat, lon`` (deg; NaN where the data have none).
    exceeding : dict of str to xarray.Dataset
        The PSDs of the ``keep`` worst exceeding stations, for the page.
    summary : dict
        ``monitor/summary.json`` (:func:`monitor_summary`).
    """

    segments: pd.DataFrame
    positions: pd.DataFrame
    exceeding: dict[str, xr.Dataset]
    summary: dict


def monitor_fleet(
    stations: Iterable[xr.Dataset],
    model: dict,
    model_path: str | os.PathLike,
    confidence: float,
    keep: int = 24,
) -> MonitorResult:
    """Judge every station's spectra against the deployed model: rule ``monitor_check``'s and the library's call.

    ``stations`` are the stations' spectra (:func:`tropobound.stages.spectra.batch_spectra`, or read one PSD bundle
    at a time, :func:`stations_of_bundles`); the first is checked against the model (:func:`check_matches`).
    Memory: at most ``keep`` stations beside the one judged, however many exceed.
    """
    import heapq

    parts, positions, worst = [], [], []  # worst: a min-heap of (lower excess dB, order, station, dataset)
    for ds in stations:
        if not parts:
            check_matches(model, model_path, ds.attrs)
        rows = judge_station(ds, model, confidence)
        parts.append(rows)
        name = str(ds["station"].values)
        where = {c: float(ds[c]) if c in ds.coords else np.nan for c in ("lat", "lon")}
        positions.append({"station": name, **where})
        hit = rows.loc[rows["verdict"] == "exceeds", "lower_excess_db"]
        if len(hit):
            heapq.heappush(worst, (float(hit.max()), len(parts), name, ds))
            if len(worst) > keep:
                heapq.heappop(worst)
    if not parts:
        raise ValueError("no station to monitor")
    segments = pd.concat(parts, ignore_index=True)
    summary = monitor_summary(segments, model, str(model_path), confidence)
    return MonitorResult(segments, pd.DataFrame(positions), {n: ds for _, _, n, ds in worst}, summary)


def stations_of_bundles(bundles: Iterable[str | os.PathLike]) -> Iterator[xr.Dataset]:
    """Yield each station's spectra from the runs' PSD bundles, one bundle open at a time."""
    from tropobound.io.products import iter_psd_bundle

    for path in bundles:
        yield from iter_psd_bundle(path)


def exceedances(segments: pd.DataFrame) -> pd.DataFrame:
    """Return the exceeding segments (``exceedances.csv``): station, start, end, worst frequency and both excesses."""
    cols = ["station", "segment", "start", "end", "worst_frequency_hz", "excess_db", "lower_excess_db"]
    return segments.loc[segments["verdict"] == "exceeds", cols].reset_index(drop=True)


def _stations_with(segments: pd.DataFrame, verdict: str) -> list[str]:
    return sorted(segments.loc[segments["verdict"] == verdict, "station"].unique().tolist())


def monitor_summary(segments: pd.DataFrame, model: dict, model_path: str, confidence: float) -> dict:
    """``summary.json``: the deployed model, the test in words, counts and stations by verdict.

    A station is *too short to judge* when none of its segments could be
    judged and one was too short; *exceeding* when one of its segments exceeds.
    """
    exceeding = _stations_with(segments, "exceeds")
    judged = set(segments.loc[segments["verdict"].isin(["exceeds", "within"]), "station"])
    too_short = sorted(set(_stations_with(segments, "too_short")) - judged)
    span_h = MIN_CORRELATION_TIMES * model["tau_s"] / 3600
    statement = (
        f"Each segment's Eq. 13 estimate is tested against the deployed bound (sigma {100 * model['sigma_m']:.2f} cm, "
        f"tau {model['tau_s'] / 3600:.2f} h): it exceeds when its lower confidence limit is above the bound at some "
        f"frequency. The test is family-wise per station at {confidence:g} (Bonferroni over the station's judged "
        f"segments and every frequency of the fit): a station that follows the model raises a false alarm with "
        f"probability at most {1 - confidence:.3g}. Faults and unstable segments are reported, not judged; a segment "
        f"shorter than {MIN_CORRELATION_TIMES:g} correlation times ({span_h:.1f} h) is too "
        "short to judge."
    )
    return {
        "model": str(model_path),
        "sigma_m": float(model["sigma_m"]),
        "tau_s": float(model["tau_s"]),
        "confidence": float(confidence),
        "statement": statement,
        "n_stations": int(segments["station"].nunique()) if len(segments) else 0,
        "n_segments": int(len(segments)),
        "segments_by_verdict": {v: int((segments["verdict"] == v).sum()) for v in VERDICTS},
        "exceeding_stations": exceeding,
        "too_short_stations": too_short,
        "fault_stations": _stations_with(segments, "fault"),
        "unstable_stations": _stations_with(segments, "unstable"),
        "passed": not exceeding,
    }


def verdict_message(summaries: dict[str, dict]) -> tuple[str, bool]:
    """One line per monitored run (``summary.json`` path -> its content) and whether every run passed."""
    lines, passed = [], True
    for path, s in summaries.items():
        exc = s["exceeding_stations"]
        passed &= not exc
        head = f"{path}: {s['n_stations']} stations against {s['model']}"
        if exc:
            lines.append(f"{head}: {len(exc)} EXCEED the deployed bound: {', '.join(exc)}")
        else:
            lines.append(f"{head}: none exceeds")
        if s["too_short_stations"]:
            lines.append(f"  too short to judge: {', '.join(s['too_short_stations'])}")
        for kind in ("fault", "unstable"):
            if s[f"{kind}_stations"]:
                lines.append(f"  with {kind} segments (not judged): {', '.join(s[f'{kind}_stations'])}")
    return "\n".join(lines), passed
