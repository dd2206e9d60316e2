"""The calibration as the run writes it: the coverage tables (CSV) and the coverage record (JSON)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from tropobound.config_types import BoundTailSection
from tropobound.errors import ConfigError
from tropobound.stages.coverage.calibration import (
    METHODS,
    PRICE_LEVELS,
    SPLITS,
    Calibration,
    HeldOutUnit,
    covered,
    lift_at,
)

__all__ = ["coverage_table", "units_table", "coverage_record", "price_curve"]


def coverage_table(cals: Sequence[Calibration]) -> pd.DataFrame:
    """``coverage.csv``: per frequency, each envelope-setting unit against the bound refitted without it."""
    parts = []
    for cal in cals:
        for u in cal.units:
            if not u.sets_envelope:
                continue
            parts.append(
                pd.DataFrame(
                    {
                        "split": u.split,
                        "unit": u.unit,
                        "record_year": u.record_year,
                        **({"channel": u.channel} if u.channel else {}),
                        "frequency_hz": u.frequency,
                        "held_out_m2_hz": u.held_out,
                        "training_m2_hz": u.training,
                        "bound_m2_hz": u.bound,
                        "margin_db": u.margin_db,
                        "exceeds": u.margin_db < 0,
                    }
                )
            )
    columns = ["split", "unit", "record_year", "frequency_hz", "held_out_m2_hz", "training_m2_hz", "bound_m2_hz"]
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=columns + ["margin_db", "exceeds"])


def units_table(cals: Sequence[Calibration]) -> pd.DataFrame:
    """``coverage_units.csv``: every held-out unit's score, whether it sets the envelope, whether it is covered."""
    rows = [
        {
            "split": u.split,
            "unit": u.unit,
            "record_year": u.record_year,
            **({"channel": u.channel} if u.channel else {}),
            "score_db": u.score_db,
            "worst_frequency_hz": u.worst_frequency,
            "sets_envelope": u.sets_envelope,
            "corrected_score_db": u.corrected_db,
            "covered": bool(covered(u.calibration_db, cal.applied_db)),
        }
        for cal in cals
        for u in cal.units
    ]
    columns = ["split", "unit", "record_year", "score_db", "worst_frequency_hz", "sets_envelope", "corrected_score_db"]
    columns += ["covered"]
    return pd.DataFrame(rows, columns=None if rows else columns).sort_values("score_db", ascending=False)


def _unit_summary(u: HeldOutUnit) -> dict:
    m = u.margin_db
    finite = np.isfinite(m)
    return {
        "split": u.split,
        "unit": u.unit,
        "record_year": u.record_year,
        **({"channel": u.channel} if u.channel else {}),
        "score_db": u.score_db,
        "worst_frequency_hz": u.worst_frequency,
        "median_margin_db": float(np.median(m[finite])) if finite.any() else None,
        "fraction_exceeding_bound": float(np.mean(m < 0)),
    }


def coverage_record(cal: Calibration) -> dict:
    """``coverage.json``: the coverage statement, the calibration's numbers, and the envelope-setting units."""
    scores = np.array([u.calibration_db for u in cal.units])
    q = [0.0, 0.5, 0.9, 0.95, 0.99, 1.0]
    return {
        "statement": cal.statement(),
        "coverage_requested": cal.requested,
        "coverage_reached": cal.reached,
        "exceedance": cal.exceedance,
        "confidence": cal.confidence,
        "about": "true PSD" if cal.corrected else "estimated PSD",
        "coverage_reachable": cal.reachable,
        "coverage_method": cal.method,
        "coverage_method_means": METHODS[cal.method],
        "n_units": cal.n_units,
        "held_out": cal.split,
        "held_out_means": SPLITS[cal.split],
        "rank": cal.rank,
        "quantile_db": cal.quantile_db,
        "applied_db": cal.applied_db,
        "noise_kept_kappa": cal.kappa,
        "tail": cal.tail.record() if cal.tail is not None else None,
        "lift_shape": "uniform" if cal.shape is None else "spread",
        "warning": cal.warning,
        "caveat": cal.caveat,
        "units_setting_envelope": int(sum(u.sets_envelope for u in cal.units)),
        "units_covered": int(np.sum(covered(scores, cal.applied_db))) if scores.size else 0,
        "score_quantiles_db": {f"{p:g}": float(np.quantile(scores, p)) for p in q} if scores.size else {},
        "calibration_scores_db": [float(v) for v in np.sort(scores)],
        "setting_units": [_unit_summary(u) for u in cal.units if u.sets_envelope],
        "method": "leave one unit out: refit the run's bound without it, score = the largest excess (dB) of its "
        "envelope over that bound"
        + ("" if cal.shape is None else " over the lift's shape (the spread of the others' envelopes)")
        + (
            "; the estimation noise's share of the scores' spread taken out (parametric bootstrap of each unit's "
            "score with its degrees of freedom, variance matching)"
            if cal.corrected
            else ""
        )
        + f"; lift = {METHODS[cal.method]}, at {cal.confidence:g} confidence, floored at 0 dB",
    }


def price_curve(
    cal: Calibration,
    sigma_m: float,
    margin_db: float,
    tail: BoundTailSection | None = None,
    levels: Sequence[float] = PRICE_LEVELS,
) -> list[dict]:
    """Return the bound's price at each level from the same held-out units: what ``bound.coverage`` is chosen by.

    Per level (:data:`~tropobound.stages.coverage.calibration.PRICE_LEVELS`, and the requested one), the lift
    :func:`~tropobound.stages.coverage.calibration.lift_at` gives with the calibration's confidence, and the
    bound's sigma with it: ``sigma_m`` (the fitted bound's, unlifted) times ``10**((lift + margin_db) / 20)``
    (a lift scales the PSD; a shaped lift by its largest value, an upper figure). A level these units cannot
    bound (or fewer than two units, none held out) is ``"refused"`` with the reason (how many units it needs);
    one they support only by the largest score says so (``"largest"``, with the level reached).
    """
    asked = [cal.requested] if cal.requested and cal.requested not in levels else []
    rows = []
    for level in sorted([*levels, *asked]):
        row = {"level": float(level), "requested": level == cal.requested}
        try:
            c = lift_at(cal.units, level, confidence=cal.confidence, tail=tail, channel=cal.channel)
        except ConfigError as err:
            c, why = None, str(err)
        else:
            why = c.warning if c.method == "none" else ""  # fewer than two units: nothing held out, nothing priced
        if c is None or c.method == "none":
            rows.append(row | {"method": "refused", "lift_db": None, "sigma_m": None, "reached": None, "why": why})
            continue
        lift = c.applied_db + margin_db
        rows.append(
            row
            | {
                "method": c.method,
                "lift_db": float(c.applied_db),
                "sigma_m": float(sigma_m * 10 ** (lift / 20.0)),
                "reached": float(c.reached),
                "why": c.warning,
            }
        )
    return rows
