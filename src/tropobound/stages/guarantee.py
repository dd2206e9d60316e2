"""The verdict of the Kalman check in the model file, and the run's exit status that carries it (rule guarantee).

Imports nothing heavy: the `guarantee` job is the last of a run and should cost no more than a process start.
"""

from __future__ import annotations

from collections.abc import Mapping

from tropobound.errors import GuaranteeBroken

__all__ = ["verdict", "guarantee"]


def verdict(fit: dict, record: dict) -> dict:
    """Return the model file (``fleet_model.json``): the fit with the Kalman check's verdict.

    Adds ``bounds`` (the check held), ``bounds_reason`` (in words, with the
    worst ratio and where it occurred) and ``kalman_check`` (the worst ratios).
    """
    w = record["where"]
    place = f"station {w['station']} segment {w['segment']}, filter {w['filter']}, output {w['output']}"
    if record["holds"]:
        reason = (
            f"Kalman check held: worst actual/predicted variance ratio {record['worst_ratio']:.15g} <= 1 "
            f"(tolerance {record['ratio_tolerance']:g}) over {record['n_segments_checked']} segments and "
            "the envelope"
        )
    else:
        reason = (
            f"Kalman check broken: actual/predicted variance ratio {record['worst_ratio']:.6g} > 1 at "
            f"{place}; a filter designed with this model under-predicts its error variance there"
        )
    return {
        **fit,
        "bounds": bool(record["holds"]),
        "bounds_reason": reason,
        "kalman_check": {k: record[k] for k in ("worst_ratio", "where", "worst_tropo_ratio", "n_segments_checked")},
    }


def guarantee(models: Mapping[str, dict], allow_violation: bool = False) -> dict:
    """Return the verdict of every run's model; :class:`~tropobound.errors.GuaranteeBroken` if one does not bound.

    With ``allow_violation`` a broken check is recorded and warned about
    instead (the user has accepted a model that is not a bound).
    """
    broken = {r: m["bounds_reason"] for r, m in models.items() if not m.get("bounds", False)}
    if broken and not allow_violation:
        raise GuaranteeBroken(
            "; ".join(f"run {r}: {why}" for r, why in broken.items())
            + '. The model files say "bounds": false; set verify.allow_violation: true to '
            "accept a model that is not a bound"
        )
    return {
        "runs": {r: {"bounds": bool(m.get("bounds", False)), "reason": m["bounds_reason"]} for r, m in models.items()},
        "allow_violation": bool(allow_violation),
        "warnings": [f"run {r}: accepted by verify.allow_violation although {why}" for r, why in broken.items()],
    }
