"""The fleet's fit, written once: the calibration, the bound lifted to it and the model record.

:func:`fit_fleet` is what rule ``fit_bound`` runs on the PSD batches' files and what
:func:`tropobound.fit_bound` runs in memory, in the same order with the same functions, so the library and the
workflow cannot drift: the envelope of every segment of every station (Eq. 19, given), the coverage calibration
on the held-out units (:mod:`tropobound.stages.coverage`), the bound offered lifted by the calibration and
``bound.margin_db`` (:func:`tropobound.stages.fit.fleet_model`), and the record of ``model/fit.json``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import pandas as pd
import xarray as xr

from tropobound.config_types import Settings
from tropobound.noise.bias import bias_bounds
from tropobound.stages.coverage import Calibration, calibrate_fleet, coverage_record, price_curve
from tropobound.stages.fit import (
    FleetFit,
    bound_constraints,
    conservatism_steps,
    coverage_fields,
    criteria_compared,
    fleet_model,
    fleet_model_record,
    grid_edge_warning,
)

__all__ = ["FleetResult", "fit_fleet"]


@dataclass(frozen=True)
class FleetResult:
    """What :func:`fit_fleet` returns.

    Attributes
    ----------
    fit : FleetFit
        The bound offered, lifted.
    envelope : xarray.Dataset
        The fleet envelope with ``bound`` and ``margin`` (``results/envelope.nc``).
    candidates : dict
        Every kind fitted to the same envelope.
    calibration : Calibration
        The held-out units' scores and the lift.
    coverage : dict
        The calibration's record (``model/coverage.json``).
    record : dict
        The model record (``model/fit.json``).
    lift_db : float
        The lift of the fitted bound's PSD: the calibration's plus ``bound.margin_db``, dB.
    """

    fit: FleetFit
    envelope: xr.Dataset
    candidates: dict
    calibration: Calibration
    coverage: dict
    record: dict
    lift_db: float


def fit_fleet(
    envelope: xr.Dataset,
    segments: pd.DataFrame,
    held_out: Sequence,
    dt: float,
    settings: Settings,
    *,
    by_year: bool,
    input_path: str | list | None,
    input_sha256: str | None = None,
    cache_dir: str | None = None,
) -> FleetResult:
    """Calibrate, fit and record the fleet's bound.

    Parameters
    ----------
    envelope : xarray.Dataset
        The fleet envelope (:func:`tropobound.stages.fit.fleet_envelope`).
    segments : pandas.DataFrame
        Every segment of every station (``segments.csv``).
    held_out : sequence
        The PSD batches' summaries (files or datasets, :func:`tropobound.stages.coverage.held_out_envelopes`).
    dt : float
        Sample interval, s.
    settings : Settings
        The configuration (its keys a model depends on, :func:`tropobound.config_types.model_settings`, are the
        record's provenance).
    by_year : bool
        ``coverage.by_year``.
    input_path, input_sha256 : str, list or None
        What the residuals came from: a file (or files), digested; or, in memory, None with the data's SHA-256.
    cache_dir : str, optional
        :mod:`tropobound.cache` directory.
    """
    b = settings.bound
    cal = calibrate_fleet(list(held_out), dt, b, by_year=by_year, cache_dir=cache_dir)
    coverage = coverage_record(cal)
    margin = b.margin_db
    lift = float(coverage["applied_db"]) + margin
    fit, out, candidates = fleet_model(envelope, dt, b, cache_dir=cache_dir, inflation_db=lift)
    coverage["price_curve"] = price_curve(cal, fit.sigma * 10 ** (-lift / 20.0), margin, b.tail)
    base = fleet_model_record(
        fit,
        out,
        dt,
        n_stations=int(segments["station"].nunique()),
        n_segments=int(segments["in_envelope"].sum()),
        input_path=input_path,
        input_sha256=input_sha256,
        settings=settings,
        candidates=candidates,
    )
    claim = coverage_fields(coverage, margin)
    edge = "" if fit.criterion == "fixed" else grid_edge_warning(fit.tau, b.tau_grid, "bound.tau_grid")
    f_c, e_c = bound_constraints(envelope)
    configured = candidates[b.model]
    psd_confidence = settings.psd.confidence
    record = {
        **base,
        "bias": bias_bounds(segments)[0] | {"window_s": settings.window.T1_s},
        **claim,
        "warnings": [*claim["warnings"], *([edge] if edge else [])],
        "conservatism": conservatism_steps(envelope, dt, b, configured, psd_confidence, coverage["applied_db"], margin),
        "tau_criteria": criteria_compared(e_c, f_c, dt, b, lift, cache_dir=cache_dir),
    }
    return FleetResult(fit, out, candidates, cal, coverage, record, lift)
