"""The fleet reduction (Eq. 19) and the bound, FOGM or FOGM + white, with the model record (rule fit_bound)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from importlib.metadata import version as _pkg_version

import numpy as np
import pandas as pd
import xarray as xr

from tropobound import __version__
from tropobound.config_types import BoundFilterSection, BoundSection, Settings, TauGrid, model_settings
from tropobound.noise.bound import BoundFit, CompositeFit, check_bound, fit_composite, fit_fogm, margins_db
from tropobound.noise.models import NoiseModel, RandomWalk, SumModel, model_components, scaled
from tropobound.spectral.envelope import merge_envelopes
from tropobound.spectral.psd import PSD_CONVENTION
from tropobound.stages.provenance import input_digest
from tropobound.units import decibel_attrs

__all__ = [
    "BOUND_MODELS",
    "FleetFit",
    "fit_bound_model",
    "fleet_envelope",
    "fleet_model",
    "inflated",
    "COMPOSITE_MODEL",
    "has_unstable",
    "pinned",
    "offered_kind",
    "offered_fit",
    "bound_constraints",
    "frontier_table",
    "fleet_model_record",
    "filter_variances",
    "filter_mission_variances",
    "criteria_compared",
    "conservatism_steps",
    "coverage_fields",
    "grid_edge_warning",
]

#: The tropospheric bounds offered (``bound.model``): the paper's FOGM, and FOGM + white noise.
BOUND_MODELS = ("fogm", "fogm_white")

#: The composite of Eq. 26 (white + FOGM + random walk): offered for a fleet with unstable segments
#: when a FOGM cannot follow their rise to low frequencies (its fit pinned at the tau grid's top).
COMPOSITE_MODEL = "fogm_white_rw"


@dataclass(frozen=True)
class FleetFit:
    """A fitted fleet bound, whichever its kind, and the scan it was chosen from.

    Attributes
    ----------
    kind : str
        One of :data:`BOUND_MODELS`.
    model : NoiseModel
        :class:`~tropobound.noise.models.FOGM`, or a
        :class:`~tropobound.noise.models.SumModel` of white noise and a FOGM.
    sigma, tau : float
        The FOGM part, m and s.
    white_level : float
        Two-sided PSD of the white part, m**2/Hz (0 for ``"fogm"``).
    criterion : str
        How tau was chosen: the ``bound.tau_criterion`` for the FOGM;
        ``"min_mean_ratio"`` (the linear program's objective) or ``"fixed"``
        for FOGM + white.
    min_margin_db, margin_frequency : float
        Smallest margin of the bound over the envelope, dB, and where, Hz.
    frontier : pandas.DataFrame
        Per scanned tau: ``tau_s``, ``sigma_m`` (and ``white_level_m2_hz``
        for FOGM + white): the tightest bound of that tau.
    inflation_db : float
        By how much the PSD was raised above the fitted bound (:func:`inflated`), dB.
    random_walk_K : float
        The random-walk part, m/s**0.5 (:data:`COMPOSITE_MODEL` only).
    """

    kind: str
    model: NoiseModel
    sigma: float
    tau: float
    white_level: float
    criterion: str
    min_margin_db: float
    margin_frequency: float
    frontier: pd.DataFrame
    inflation_db: float = 0.0
    random_walk_K: float = 0.0


def _composite_values(envelope: np.ndarray, f: np.ndarray, dt: float, taus: list, components: tuple) -> tuple:
    """:func:`~tropobound.noise.bound.fit_composite` as plain values, so that :mod:`tropobound.cache` can keep it."""
    c = fit_composite(envelope, f, dt, taus, components)
    return (c.level, c.sigma_g, c.tau_g, c.K, c.objective, c.min_margin_db, c.margin_frequency, c.feasible)


def _composite(
    envelope: np.ndarray, f: np.ndarray, dt: float, taus, components: tuple, cache_dir: str | None
) -> CompositeFit:
    """:func:`~tropobound.noise.bound.fit_composite`, read back from ``cache_dir`` for an envelope solved before."""
    from tropobound.cache import memoize

    values = memoize(_composite_values, cache_dir)(envelope, f, dt, [float(t) for t in taus], tuple(components))
    return CompositeFit(*values, components=tuple(components))


def _fogm_values(envelope: np.ndarray, f: np.ndarray, dt: float, criterion: str, tau, taus: np.ndarray) -> tuple:
    """:func:`~tropobound.noise.bound.fit_fogm` as plain values, so that :mod:`tropobound.cache` can keep it."""
    b = fit_fogm(envelope, f, dt, criterion=criterion, tau=tau, tau_grid=taus)
    return (b.sigma, b.tau, b.criterion, b.min_margin_db, b.margin_frequency, b.frontier_tau, b.frontier_sigma)


def _fogm(
    envelope: np.ndarray, f: np.ndarray, dt: float, criterion: str, tau, taus: np.ndarray, cache_dir: str | None
) -> BoundFit:
    """:func:`~tropobound.noise.bound.fit_fogm`, read back from ``cache_dir`` for an envelope fitted before."""
    from tropobound.cache import memoize

    tau = None if tau is None else float(tau)
    return BoundFit(*memoize(_fogm_values, cache_dir)(envelope, f, dt, criterion, tau, np.asarray(taus, dtype=float)))


def fit_bound_model(
    envelope: np.ndarray, f: np.ndarray, dt: float, bound: BoundSection, kind: str, cache_dir: str | None = None
) -> FleetFit:
    """Fit a bound of kind ``kind`` to an envelope, with the ``bound`` settings (tau grid and criterion).

    ``"fogm"`` is :func:`~tropobound.noise.bound.fit_fogm` (the smallest
    sigma per tau, Eq. 19); ``"fogm_white"`` is
    :func:`~tropobound.noise.bound.fit_composite` with the white and FOGM
    columns: one linear program per tau for the tightest (white level,
    sigma**2) pair, tau chosen by the programs' objective (the mean ratio of
    bound to envelope over the frequency grid), or fixed at ``tau_s`` under
    ``tau_criterion: fixed``. With ``cache_dir`` the fit (the FOGM's scan, the linear programs) is kept in
    :mod:`tropobound.cache`, keyed on the envelope: a rerun that leaves the envelope unchanged does not fit it again.
    """
    g = bound.tau_grid
    taus = np.geomspace(g.min_s, g.max_s, g.n)
    criterion = bound.tau_criterion
    if kind == "fogm":
        if criterion == "min_predicted_variance":
            return _fogm_for_filter(envelope, f, dt, bound, taus)
        fit = _fogm(envelope, f, dt, criterion, bound.tau_s, taus, cache_dir)
        frontier = pd.DataFrame({"tau_s": fit.frontier_tau, "sigma_m": fit.frontier_sigma})
        return FleetFit(
            kind, fit.model, fit.sigma, fit.tau, 0.0, fit.criterion, fit.min_margin_db, fit.margin_frequency, frontier
        )
    if kind == "fogm_white":
        comp = scan = _composite(envelope, f, dt, taus, ("white", "fogm"), cache_dir)  # the programs' own choice
        feas = scan.feasible
        frontier = pd.DataFrame(
            {"tau_s": feas["tau_g_s"], "sigma_m": feas["sigma_g"], "white_level_m2_hz": feas["level"]}
        )
        label = criterion if criterion in ("fixed", "min_predicted_variance") else "min_mean_ratio"
        if criterion == "fixed":
            comp = _composite(envelope, f, dt, [float(bound.tau_s)], ("white", "fogm"), cache_dir)
        elif criterion == "min_predicted_variance":
            best = float(frontier["tau_s"].iloc[int(np.argmin(filter_variances(frontier, dt, bound)))])
            comp = _composite(envelope, f, dt, [best], ("white", "fogm"), cache_dir)
        return FleetFit(
            kind,
            comp.model,
            comp.sigma_g,
            comp.tau_g,
            comp.level,
            label,
            comp.min_margin_db,
            comp.margin_frequency,
            frontier,
        )
    if kind == COMPOSITE_MODEL:
        comps = ("white", "fogm", "random_walk")
        pos = f > 0  # a random walk's PSD is infinite at 0 Hz: that constraint holds, and it has no ratio
        comp = _composite(envelope[pos], f[pos], dt, taus, comps, cache_dir)
        frontier = pd.DataFrame(
            {
                "tau_s": comp.feasible["tau_g_s"],
                "sigma_m": comp.feasible["sigma_g"],
                "white_level_m2_hz": comp.feasible["level"],
            }
        )
        model = comp.model
        if comp.K == 0:  # the program left the walk out: a filter cannot carry a state of zero noise at phi = 1
            model = SumModel(tuple(c for c in model.components if not isinstance(c, RandomWalk)))
        return FleetFit(
            kind,
            model,
            comp.sigma_g,
            comp.tau_g,
            comp.level,
            "min_mean_ratio",
            comp.min_margin_db,
            comp.margin_frequency,
            frontier,
            random_walk_K=comp.K,
        )
    raise ValueError(f"unknown bound model {kind!r}; choose from {BOUND_MODELS + (COMPOSITE_MODEL,)}")


def filter_variances(frontier: pd.DataFrame, dt: float, bound: BoundSection) -> np.ndarray:
    """Per frontier point, the zenith tropospheric variance ``bound.filter`` predicts at its mission end, m**2.

    The filter is the worked example's static receiver
    (:func:`~tropobound.noise.kalman.mission_variances`) with the
    measurement interval ``filter.interval_s`` (the data's ``dt`` when
    null), ranging noise ``filter.sigma_range_m`` and mission duration
    ``filter.mission_s``; each point's model is a FOGM of ``sigma_m``,
    ``tau_s`` (plus white noise of ``white_level_m2_hz`` where the frontier has it).
    """
    from tropobound.noise.models import FOGM, WhiteNoise

    models = [FOGM(float(s), float(t)) for s, t in zip(frontier["sigma_m"], frontier["tau_s"])]
    if "white_level_m2_hz" in frontier:
        models = [SumModel((WhiteNoise(float(w)), m)) for w, m in zip(frontier["white_level_m2_hz"], models)]
    return filter_mission_variances(models, dt, bound.filter)


def filter_mission_variances(models: list[NoiseModel], dt: float, flt: BoundFilterSection) -> np.ndarray:
    """Per model (one kind), the zenith tropospheric variance the filter ``bound.filter`` predicts at its mission end.

    :func:`~tropobound.noise.kalman.mission_variances` measuring every ``flt.interval_s`` (the data's ``dt``, s,
    when null) with ranging noise ``flt.sigma_range_m``, for ``flt.mission_s``; m**2.
    """
    from tropobound.noise.kalman import mission_variances

    return mission_variances(models, float(flt.interval_s or dt), flt.mission_s, flt.sigma_range_m)


#: Taus per refinement of :func:`_fogm_for_filter`: a bracket of two grid steps cut into 16.
REFINE_POINTS = 17


def _fogm_for_filter(envelope: np.ndarray, f: np.ndarray, dt: float, bound: BoundSection, taus: np.ndarray) -> FleetFit:
    """Return the FOGM of the frontier whose predicted mission variance (:func:`filter_variances`) is smallest.

    The grid's best point is refined between its neighbours (sigma the smallest bounding one at each tau): twice,
    :data:`REFINE_POINTS` taus evenly spaced in log tau whose filters run all at once, the second time between the
    first's best point's neighbours. The smallest-sigma point is a candidate too, so the choice never predicts more
    than ``min_sigma``'s.
    """
    from tropobound.noise.bound import min_sigma

    scan = fit_fogm(envelope, f, dt, criterion="min_sigma", tau_grid=taus)
    frontier = pd.DataFrame({"tau_s": scan.frontier_tau, "sigma_m": scan.frontier_sigma})

    def variances(tau: np.ndarray) -> np.ndarray:
        points = pd.DataFrame({"tau_s": tau, "sigma_m": [min_sigma(envelope, f, dt, float(t)) for t in tau]})
        return filter_variances(points, dt, bound)

    on_grid = filter_variances(frontier, dt, bound)
    i = int(np.argmin(on_grid))
    tried = np.array([float(taus[i]), float(scan.tau)])
    predicted = np.r_[on_grid[i], variances(tried[1:])]  # the grid's best point is predicted already
    lo, hi = np.log(taus[max(i - 1, 0)]), np.log(taus[min(i + 1, taus.size - 1)])
    for _ in range(2):
        grid = np.exp(np.linspace(lo, hi, REFINE_POINTS))
        v = variances(grid)
        k = int(np.argmin(v))
        tried, predicted = np.r_[tried, grid], np.r_[predicted, v]
        lo, hi = np.log(grid[max(k - 1, 0)]), np.log(grid[min(k + 1, grid.size - 1)])
    best = float(tried[int(np.argmin(predicted))])
    fit = fit_fogm(envelope, f, dt, criterion="fixed", tau=best, tau_grid=taus)
    return FleetFit(
        "fogm",
        fit.model,
        fit.sigma,
        fit.tau,
        0.0,
        "min_predicted_variance",
        fit.min_margin_db,
        fit.margin_frequency,
        frontier,
    )


def criteria_compared(
    envelope: np.ndarray, f: np.ndarray, dt: float, bound: BoundSection, db: float = 0.0, cache_dir: str | None = None
) -> list[dict]:
    """Return the FOGM each tau criterion picks from the same envelope, raised by ``db``, and what the filter predicts.

    Returns one record per criterion (``min_sigma``, ``min_log_excess``,
    ``min_predicted_variance``): ``tau_s``, ``sigma_m`` and the zenith
    tropospheric sd ``bound.filter`` predicts at its mission end
    (``predicted_sd_m``, :func:`filter_variances`). With ``cache_dir``, the
    three fits and their filters are read back when the envelope and the
    settings are unchanged (:mod:`tropobound.cache`).
    """
    from tropobound.cache import memoize

    rows = memoize(_criteria_rows, cache_dir)(envelope, f, dt, bound, float(db))
    keys = ("criterion", "tau_s", "sigma_m", "predicted_sd_m")
    return [dict(zip(keys, row, strict=True)) for row in rows]


def _criteria_rows(envelope: np.ndarray, f: np.ndarray, dt: float, bound: BoundSection, db: float) -> list[tuple]:
    """:func:`criteria_compared`'s records as ``(criterion, tau_s, sigma_m, predicted_sd_m)`` tuples (cacheable)."""
    out = []
    g = 10.0 ** (db / 20.0)
    for c in ("min_sigma", "min_log_excess", "min_predicted_variance"):
        fit = fit_bound_model(envelope, f, dt, bound.model_copy(update={"tau_criterion": c, "tau_s": None}), "fogm")
        point = pd.DataFrame({"tau_s": [fit.tau], "sigma_m": [fit.sigma * g]})
        var = float(filter_variances(point, dt, bound)[0])
        out.append((c, float(fit.tau), float(fit.sigma * g), float(np.sqrt(var))))
    return out


def conservatism_steps(
    env: xr.Dataset,
    dt: float,
    bound: BoundSection,
    fitted: FleetFit,
    confidence: float,
    calibration_db: float,
    margin_db: float,
) -> list[dict]:
    """Return what each conservative step costs in sigma, from the paper's bound to the model offered.

    The steps, each on top of the one before: the paper's bound (Eq. 19 on
    the Eq. 13 estimates: ``estimate_envelope`` when the run took
    confidence limits, refitted there); the envelope of the upper
    ``psd.confidence`` limits (when set); the calibrated lift to
    ``bound.coverage``; the fixed ``bound.margin_db``. ``fitted`` is the
    run's fit of its kind to ``env`` (:func:`fleet_model`'s candidate, its
    lift undone here). Each record: ``step``, ``sigma_m``, ``tau_s`` and
    ``sigma_ratio`` to the paper's.
    """
    sigma, tau = fitted.sigma * 10 ** (-fitted.inflation_db / 20), fitted.tau
    steps = []
    if confidence and "estimate_envelope" in env:
        f, e = bound_constraints(env)
        est = env["estimate_envelope"].values
        paper = fit_bound_model(np.concatenate([est, e[est.size :]]), f, dt, bound, fitted.kind)
        steps.append(("the paper's bound (Eq. 19 on the Eq. 13 estimates)", paper.sigma, paper.tau))
        steps.append((f"envelope of the upper {confidence:g} confidence limits (psd.confidence)", sigma, tau))
    else:
        steps.append(("the paper's bound (Eq. 19 on the Eq. 13 estimates)", sigma, tau))
    if calibration_db:
        steps.append(
            (f"calibrated lift {calibration_db:.3g} dB (bound.coverage)", sigma * 10 ** (calibration_db / 20), tau)
        )
    if margin_db:
        total = calibration_db + margin_db
        steps.append((f"fixed margin {margin_db:.3g} dB (bound.margin_db)", sigma * 10 ** (total / 20), tau))
    base = steps[0][1]
    return [{"step": s, "sigma_m": float(x), "tau_s": float(t), "sigma_ratio": float(x / base)} for s, x, t in steps]


def grid_edge_warning(tau: float, grid: TauGrid, key: str, what: str = "tau") -> str:
    """Return a warning when a fitted correlation time sits at an end of its scan grid (``""`` otherwise).

    At an end the objective may still be falling: the best bound can lie beyond the grid, so the
    message names the grid key to widen.
    """
    lo, hi = grid.min_s, grid.max_s
    for end, value, side in (("min_s", lo, "lower"), ("max_s", hi, "upper")):
        if abs(tau - value) <= 1e-9 * value:
            return (
                f"{what} = {tau:.6g} s is at the {side} end of {key} ({end} = {value:g} s): the tightest bound may "
                f"lie beyond it; widen {key}.{end}"
            )
    return ""


def coverage_fields(coverage: dict, margin_db: float) -> dict:
    """Return the model record's coverage claim and lift, from the calibration's record (``model/coverage.json``).

    Top-level ``coverage_requested``, ``coverage_reached``, ``n_units`` and
    ``held_out`` (what a unit is); ``coverage`` with the statement in words
    and the calibration's numbers; ``inflation``: the lift of the fitted
    bound's PSD, dB (``calibration_db`` + ``margin_db``); ``warnings``.
    """
    keys = ("statement", "coverage_requested", "coverage_reached", "coverage_reachable", "n_units", "held_out")
    keys += ("held_out_means", "rank", "quantile_db", "applied_db", "warning")
    keys += ("exceedance", "confidence", "about", "coverage_method", "coverage_method_means", "tail", "caveat")
    keys += ("price_curve",)
    return {
        "coverage_requested": coverage["coverage_requested"],
        "coverage_reached": coverage["coverage_reached"],
        "confidence": coverage["confidence"],
        "exceedance": coverage["exceedance"],
        "coverage_method": coverage["coverage_method"],
        "n_units": coverage["n_units"],
        "held_out": coverage["held_out"],
        "coverage": {k: coverage[k] for k in keys} | {"record": "model/coverage.json"},
        "inflation": {
            "db": float(coverage["applied_db"]) + margin_db,
            "calibration_db": float(coverage["applied_db"]),
            "margin_db": margin_db,
        },
        "warnings": [w for w in (coverage["warning"], coverage.get("caveat", "")) if w],
    }


def inflated(fit: FleetFit, db: float, envelope: np.ndarray, f: np.ndarray, dt: float) -> FleetFit:
    """Return the fit with its PSD raised by ``db`` dB (:func:`~tropobound.noise.models.scaled`), margins rechecked.

    sigma scales by ``10**(db/20)``, the white level by ``10**(db/10)``, tau
    is kept; the scan (``frontier``) stays the fitted one.
    """
    if db == 0:
        return fit
    model = scaled(fit.model, db)
    margin, at = check_bound(model.sampled_psd(f, dt), envelope, f)
    g = 10.0 ** (db / 10.0)
    return replace(
        fit,
        model=model,
        sigma=fit.sigma * np.sqrt(g),
        white_level=fit.white_level * g,
        random_walk_K=fit.random_walk_K * np.sqrt(g),
        min_margin_db=margin,
        margin_frequency=at,
        inflation_db=fit.inflation_db + db,
    )


def fleet_envelope(parts: list[xr.Dataset]) -> xr.Dataset:
    """Merge batch envelopes into the fleet envelope (Eq. 19), and the unstable segments' periodogram envelope."""
    out = merge_envelopes(parts)
    out.attrs.update(parts[0].attrs)
    estimates = [p["estimate_envelope"].values for p in parts if "estimate_envelope" in p]
    if estimates:
        out["estimate_envelope"] = ("frequency", np.max(estimates, axis=0), parts[0]["estimate_envelope"].attrs)
    if "unstable_envelope" in parts[0]:  # the same reduction (Eq. 19) on the periodogram bins
        names = {
            "unstable_envelope": "envelope",
            "unstable_envelope_station": "envelope_station",
            "unstable_envelope_segment": "envelope_segment",
            "unstable_frequency": "frequency",
        }
        u = merge_envelopes([p[list(names)[:3]].rename(names) for p in parts]).rename({v: k for k, v in names.items()})
        for v in names:
            u[v].attrs = parts[0][v].attrs
        out = out.merge(u)
    return out


def pinned(fit: FleetFit, bound: BoundSection) -> bool:
    """Whether a FOGM fit sits at the tau grid's top: it cannot follow an unstable envelope's 1/f^n rise."""
    return fit.tau >= bound.tau_grid.max_s * (1 - 1e-9)


def offered_kind(configured: FleetFit, bound: BoundSection, unstable: bool) -> str:
    """Return the kind a run offers given the fit of ``bound.model``.

    That kind, or the composite of Eq. 26 when the constraints hold unstable segments' periodograms and that fit is
    :func:`pinned`.
    """
    if unstable and configured.kind != COMPOSITE_MODEL and pinned(configured, bound):
        return COMPOSITE_MODEL
    return configured.kind


def offered_fit(
    envelope: np.ndarray, f: np.ndarray, dt: float, bound: BoundSection, unstable: bool, cache_dir: str | None = None
) -> FleetFit:
    """Return the bound a run offers for these constraints (:func:`offered_kind`), fitted."""
    fit = fit_bound_model(envelope, f, dt, bound, bound.model, cache_dir)
    kind = offered_kind(fit, bound, unstable)
    return fit if kind == fit.kind else fit_bound_model(envelope, f, dt, bound, kind, cache_dir)


def has_unstable(env: xr.Dataset) -> bool:
    """Whether the fleet envelope holds unstable segments' periodograms (:func:`fleet_envelope`)."""
    return "unstable_envelope" in env and bool(np.any(env["unstable_envelope"].values > -np.inf))


def bound_constraints(env: xr.Dataset) -> tuple[np.ndarray, np.ndarray]:
    """Return the frequencies (Hz) and PSD levels a bound must clear: the Eq. 13 envelope, and the unstable one."""
    f, e = env["frequency"].values, env["envelope"].values
    if not has_unstable(env):
        return f, e
    fu, eu = env["unstable_frequency"].values, env["unstable_envelope"].values
    keep = eu > -np.inf
    return np.concatenate([f, fu[keep]]), np.concatenate([e, eu[keep]])


def fleet_model(
    env: xr.Dataset, dt: float, bound: BoundSection, cache_dir: str | None = None, inflation_db: float = 0.0
) -> tuple[FleetFit, xr.Dataset, dict]:
    """Fit the configured bound (``bound.model``) to the fleet envelope and add it to the envelope dataset.

    Parameters
    ----------
    env : xarray.Dataset
        From :func:`fleet_envelope`.
    dt : float
        Sample interval, s.
    bound : BoundSection
        The ``bound`` section of the configuration.
    cache_dir : str, optional
        :mod:`tropobound.cache` directory for the linear programs (:func:`fit_bound_model`).
    inflation_db : float
        Raise every candidate's PSD by this (dB, :func:`inflated`): ``bound.inflation``
        (:func:`tropobound.stages.coverage.inflation_db`).

    Returns
    -------
    fit : FleetFit
        The configured bound.
    out : xarray.Dataset
        ``env`` with ``bound`` (its sampled PSD) and ``margin``.
    candidates : dict
        Every kind of :data:`BOUND_MODELS` fitted to the same envelope, for the
        comparison the Kalman check and the report make.
    """
    f, e = bound_constraints(env)
    unstable = has_unstable(env)
    kinds = BOUND_MODELS + ((COMPOSITE_MODEL,) if unstable or bound.model == COMPOSITE_MODEL else ())
    candidates = {k: inflated(fit_bound_model(e, f, dt, bound, k, cache_dir), inflation_db, e, f, dt) for k in kinds}
    fit = candidates[offered_kind(candidates[bound.model], bound, unstable)]
    f, e = env["frequency"].values, env["envelope"].values
    out = env.copy()
    out["bound"] = (
        "frequency",
        fit.model.sampled_psd(f, dt),
        {
            "units": "m2 Hz-1",
            "long_name": "PSD of the bounding FOGM, sampled at the data interval"
            if fit.kind == "fogm"
            else f"PSD of the bounding {fit.kind} model, sampled at the data interval",
            "psd_convention": PSD_CONVENTION,
            "bound_model": fit.kind,
            "sigma_m": fit.sigma,
            "tau_s": fit.tau,
            "white_level_m2_hz": fit.white_level,
        },
    )
    marg = margins_db(out["bound"].values, e)
    out["margin"] = ("frequency", marg, decibel_attrs("bound over envelope (inf where envelope <= 0)"))
    if unstable:
        fu, eu = env["unstable_frequency"].values, env["unstable_envelope"].values
        out["unstable_bound"] = ("unstable_frequency", fit.model.sampled_psd(fu, dt), out["bound"].attrs)
        mu = margins_db(out["unstable_bound"].values, eu)
        out["unstable_margin"] = (
            "unstable_frequency",
            mu,
            decibel_attrs("bound over unstable envelope"),
        )
    out.attrs.update(
        {
            "Conventions": "CF-1.8",
            "title": f"tropobound fleet envelope and {fit.kind} bound",
            "psd_convention": PSD_CONVENTION,
            "sample_interval_s": dt,
        }
    )
    return fit, out, candidates


def frontier_table(fit: FleetFit) -> pd.DataFrame:
    """Return the (tau, tightest bound) frontier as a table, with the fitted point inserted and flagged.

    The fitted point is the bound before any inflation (the offered model is
    ``10**(inflation_db/20)`` above it in sigma), so it lies on the frontier.
    """
    table = fit.frontier.assign(chosen=False)
    g = 10.0 ** (fit.inflation_db / 10.0)
    row = {"tau_s": fit.tau, "sigma_m": fit.sigma / np.sqrt(g)}
    if "white_level_m2_hz" in table:
        row["white_level_m2_hz"] = fit.white_level / g
    chosen = pd.DataFrame([{**row, "chosen": True}])
    return pd.concat([table, chosen], ignore_index=True).sort_values("tau_s", kind="stable").reset_index(drop=True)


def _model_fields(fit: FleetFit, dt: float) -> dict:
    d = fit.model.state_space(dt)
    return {
        "model": fit.kind,
        "components": model_components(fit.model),
        "sigma_m": fit.sigma,
        "tau_s": fit.tau,
        "white_level_m2_hz": fit.white_level,
        "white_var_m2": fit.white_level / dt,
        "tau_criterion": fit.criterion,
        "min_margin_db": fit.min_margin_db,
        "min_margin_frequency_hz": fit.margin_frequency,
        "random_walk_K_m_per_sqrt_s": fit.random_walk_K,
        "phi": float(d.F[0, 0]),
        "q_m2": float(d.Q[0, 0]),
    }


def _provenance(input_path: str | list | None, input_sha256: str | None, settings: Settings) -> dict:
    """Return what a model was fitted with: the versions, the input (a file's digest, or the data's) and settings."""
    source = input_digest(input_path) if input_path is not None else (IN_MEMORY, input_sha256)
    return {
        "tropobound_version": __version__,
        "numpy": _pkg_version("numpy"),
        "scipy": _pkg_version("scipy"),
        "xarray": _pkg_version("xarray"),
        **dict(zip(("input", "input_sha256"), source)),
        "config": model_settings(settings),
    }


#: How a model record names residuals given in memory (:func:`tropobound.fit_bound`).
IN_MEMORY = "<residuals given to tropobound.fit_bound>"


def fleet_model_record(
    fit: FleetFit,
    env: xr.Dataset,
    dt: float,
    n_stations: int,
    n_segments: int,
    input_path: str | list | None,
    settings: Settings,
    candidates: dict | None = None,
    input_sha256: str | None = None,
) -> dict:
    """Return the ``fleet_model.json`` record: the bound, its discrete form, what it was fitted on, the alternatives.

    ``components`` lists the model as ``{"kind", parameters}`` records
    (:func:`~tropobound.noise.models.model_from_components` reads it back);
    ``sigma_m``, ``tau_s``, ``phi`` and ``q_m2`` are its FOGM part and
    ``white_var_m2`` the variance of its white part per sample (0 for the
    FOGM), which a filter adds to its measurement noise through the mapping
    function. ``candidates`` holds every kind fitted to the same envelope. ``input_path`` None: residuals
    given in memory, recorded as :data:`IN_MEMORY` with their ``input_sha256``.
    """
    i = int(np.argmin(env["margin"].values))
    # The driving station: the one setting the envelope where the bound is tightest.
    driving = (str(env["envelope_station"].values[i]), int(env["envelope_segment"].values[i]))
    unstable = {}
    if "unstable_margin" in env:
        j = int(np.argmin(env["unstable_margin"].values))
        n_unstable = int((env["unstable_envelope"].values > -np.inf).sum())
        unstable = {
            "unstable_envelope": {
                "bins": n_unstable,
                "min_margin_db": float(env["unstable_margin"].values[j]),
                "min_margin_frequency_hz": float(env["unstable_frequency"].values[j]),
                "station": str(env["unstable_envelope_station"].values[j]),
                "segment": int(env["unstable_envelope_segment"].values[j]),
                "method": "log-binned periodograms of the unstable segments (Section 5.2), upper psd.confidence limits",
            }
        }
        if env["unstable_margin"].values[j] < env["margin"].values[i]:
            driving = (unstable["unstable_envelope"]["station"], unstable["unstable_envelope"]["segment"])
    fields = _model_fields(fit, dt)
    configured = settings.bound.model
    return {
        **{k: fields[k] for k in ("model", "components", "sigma_m", "tau_s", "white_level_m2_hz", "white_var_m2")},
        "tau_criterion": fit.criterion,
        "window_T1_s": settings.window.T1_s,
        "window_T2_s": settings.window.T2_s,
        "psd_convention": PSD_CONVENTION,
        "psd_units": "m2 Hz-1",
        "estimator": settings.psd.estimator,
        "psd_confidence": settings.psd.confidence,
        "sample_interval_s": dt,
        "frequency_band_hz": [float(env["frequency"].values[0]), float(env["frequency"].values[-1])],
        "n_frequencies": int(env.sizes["frequency"]),
        "n_stations": n_stations,
        "n_segments": n_segments,
        "min_margin_db": fit.min_margin_db,
        "min_margin_frequency_hz": fit.margin_frequency,
        "driving_station": driving[0],
        "driving_segment": driving[1],
        "random_walk_K_m_per_sqrt_s": fields["random_walk_K_m_per_sqrt_s"],
        "model_choice": "as configured (bound.model)"
        if fit.kind == configured
        else f"{fit.kind} instead of the configured {configured}: the fleet has unstable segments and the "
        f"{configured} fit is pinned at the largest tau of the grid (it cannot follow their rise to low frequencies)",
        **unstable,
        "phi": fields["phi"],
        "q_m2": fields["q_m2"],
        "candidates": {k: _model_fields(c, dt) for k, c in (candidates or {fit.kind: fit}).items()},
        "provenance": _provenance(input_path, input_sha256, settings),
    }
