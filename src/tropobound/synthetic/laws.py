"""Population laws with known truth, for checking tail probabilities by Monte Carlo.

A *law* draws each station's FOGM sigma and tau, its white noise and its
slow (seasonal) modulation. Its truth is analytic: a station's true PSD through
the Langel window is ``sigma_max**2 W(f; tau) + white**2 W_0(f)`` (Eq. 11-13 of
its ACF, :func:`true_psds`), so the true PSDs of 10**5 or more new stations are
computed from their parameters, without series. A fitted fleet's estimates come
from simulated series through the project's own Eq. 13 estimator
(:func:`fleet_estimates`).

The five laws of ``benchmarks/tail.py`` (:data:`LAWS`):

- ``bounded``: sigma uniform in [3, 9] cm, tau log-uniform in [1, 4] h (a population with an endpoint);
- ``lognormal``: ln sigma ~ N(ln 5 cm, 0.2), ln tau ~ N(ln 2 h, 0.3) (an unbounded, light tail);
- ``pareto``: the lognormal law with a tenth of the stations' sigma multiplied by a Pareto(4) factor
  (a heavy-tailed share: a power-law tail of the PSD);
- ``heavy``: the lognormal law with 2 % of the stations' sigma multiplied by a Pareto(2) factor (a rare,
  heavier share: few of 100 stations show it);
- ``bounded_short``: the bounded law with a fifth of the stations' records 20 to 60 days long (their estimates
  have few degrees of freedom: the scores' noise is large where it sets the tail).

Each has half its stations with white noise (sd uniform in [0, 5] mm) and a
third slowly varying (sigma modulated by up to 20 % over the record; the truth
at the largest sigma, what the noisiest stretch's estimate estimates).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from tropobound.noise.models import FOGM
from tropobound.spectral.psd import max_lag_samples, psd_from_acf

__all__ = [
    "Law",
    "LAWS",
    "Stations",
    "FleetResult",
    "draw",
    "fleet_parameters",
    "true_psds",
    "fleet_estimates",
    "quantile_bound",
    "check_fleet",
    "WorkflowFleet",
    "workflow_fleet",
]


@dataclass(frozen=True)
class Law:
    """A population law of stations (module docstring).

    Attributes
    ----------
    name : str
    sigma : tuple
        ``("uniform", lo, hi)`` (m) or ``("lognormal", median, log sd)``.
    tau : tuple
        ``("loguniform", lo, hi)`` (s) or ``("lognormal", median, log sd)``.
    pareto_share, pareto_alpha : float
        Share of stations whose sigma is multiplied by a Pareto(alpha) factor (>= 1).
    white_share, white_max_m : float
        Share of stations with white noise, and its largest sd (uniform from 0).
    slow_share, slow_max : float
        Share of slowly varying stations, and the largest relative modulation of their sigma.
    short_share, short_days : float, tuple
        Share of stations with a short record, and its length's range (days, uniform); a short station is not
        slowly varying (its truth is its one sigma). Only fleets drawn as series (:func:`fleet_parameters`) use it.
    """

    name: str
    sigma: tuple
    tau: tuple
    pareto_share: float = 0.0
    pareto_alpha: float = 4.0
    white_share: float = 0.5
    white_max_m: float = 0.005
    slow_share: float = 1.0 / 3.0
    slow_max: float = 0.2
    short_share: float = 0.0
    short_days: tuple = (20.0, 60.0)


LAWS = {
    "bounded": Law("bounded", ("uniform", 0.03, 0.09), ("loguniform", 3600.0, 4 * 3600.0)),
    "lognormal": Law("lognormal", ("lognormal", 0.05, 0.2), ("lognormal", 7200.0, 0.3)),
    "pareto": Law("pareto", ("lognormal", 0.05, 0.2), ("lognormal", 7200.0, 0.3), pareto_share=0.1),
    "heavy": Law("heavy", ("lognormal", 0.05, 0.2), ("lognormal", 7200.0, 0.3), pareto_share=0.02, pareto_alpha=2.0),
    "bounded_short": Law("bounded_short", ("uniform", 0.03, 0.09), ("loguniform", 3600.0, 4 * 3600.0), short_share=0.2),
}


@dataclass(frozen=True)
class Stations:
    """Drawn stations' parameters: sigma (m, its largest over the record), tau (s), white sd (m), modulation.

    ``record_days``: each station's record length (days; ``inf``: the whole record), None when the law has no
    short records.
    """

    sigma_m: np.ndarray
    tau_s: np.ndarray
    white_m: np.ndarray
    modulation: np.ndarray
    record_days: np.ndarray | None = None

    def __len__(self) -> int:
        """Return the number of stations."""
        return self.sigma_m.size

    def __getitem__(self, index: slice) -> Stations:
        """Return the stations ``index`` selects."""
        days = None if self.record_days is None else self.record_days[index]
        return Stations(self.sigma_m[index], self.tau_s[index], self.white_m[index], self.modulation[index], days)


def _marginal(spec: tuple, n: int, rng: np.random.Generator) -> np.ndarray:
    kind, a, b = spec
    if kind == "uniform":
        return rng.uniform(a, b, n)
    if kind == "loguniform":
        return np.exp(rng.uniform(np.log(a), np.log(b), n))
    if kind == "lognormal":
        return a * np.exp(b * rng.standard_normal(n))
    raise ValueError(f"unknown marginal {kind!r}")


def draw(law: Law, n: int, rng: np.random.Generator) -> Stations:
    """Draw ``n`` stations of ``law``."""
    sigma = _marginal(law.sigma, n, rng)
    heavy = rng.random(n) < law.pareto_share
    sigma[heavy] *= 1.0 + rng.pareto(law.pareto_alpha, int(heavy.sum()))
    tau = _marginal(law.tau, n, rng)
    white = np.where(rng.random(n) < law.white_share, rng.uniform(0.0, law.white_max_m, n), 0.0)
    modulation = np.where(rng.random(n) < law.slow_share, rng.uniform(0.0, law.slow_max, n), 0.0)
    if not law.short_share:
        return Stations(sigma, tau, white, modulation)
    short = rng.random(n) < law.short_share
    days = np.where(short, rng.uniform(*law.short_days, n), np.inf)
    return Stations(sigma, tau, white, np.where(short, 0.0, modulation), days)


def fleet_parameters(st: Stations) -> dict[str, np.ndarray]:
    """Return the stations as :func:`~tropobound.synthetic.fleet.generate_fleet`'s ``parameters``.

    The generator's seasonal sigma is ``sigma (1 + a cos(...))``; its largest value is the law's sigma, so
    ``sigma = sigma_max / (1 + a)`` with ``a`` the law's modulation.
    """
    out = {
        "sigma_m": st.sigma_m / (1.0 + st.modulation),
        "tau_s": st.tau_s,
        "white_sigma_m": st.white_m,
        "seasonal_amplitude": st.modulation,
    }
    if st.record_days is not None:
        out["record_days"] = st.record_days
    return out


def true_psds(st: Stations, dt: float, T1: float, T2: float, pad_factor: int = 4) -> np.ndarray:
    """Each station's true PSD through the Langel window at its largest sigma, m2/Hz, ``(n, frequency)``.

    On :func:`~tropobound.spectral.psd.frequency_grid` (the Eq. 13 estimates' grid).
    """
    K = max_lag_samples(T2, dt)
    lags = np.arange(K + 1) * dt
    R = st.sigma_m[:, None] ** 2 * np.exp(-lags[None, :] / st.tau_s[:, None])
    R[:, 0] += st.white_m**2
    return psd_from_acf(R, dt, T1, T2, pad_factor)


def fleet_estimates(
    st: Stations, n_samples: int, dt: float, T1: float, T2: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Simulate each station's series and take its Eq. 13 estimate (one segment a station).

    The FOGM is an exact AR(1) at ``dt``; a slowly varying station's is
    multiplied by ``1 - m + m cos(2 pi t / record)`` scaled so its largest
    sigma is the drawn one; white noise is added.

    Returns
    -------
    frequency : numpy.ndarray
        Hz.
    psd : numpy.ndarray
        ``(n, frequency)`` Eq. 13 estimates, m2/Hz.
    dof : numpy.ndarray
        Their degrees of freedom (:func:`~tropobound.spectral.confidence.segment_dof`).
    """
    from scipy.signal import lfilter

    from tropobound.spectral.confidence import segment_dof
    from tropobound.spectral.psd import segment_psds

    n = len(st)
    x = np.empty((n, n_samples))
    t = np.arange(n_samples) / n_samples
    for i in range(n):
        phi, q = FOGM(1.0, float(st.tau_s[i])).discrete(dt)
        e = rng.standard_normal(n_samples) * np.sqrt(q)
        e[0] = rng.standard_normal()
        fogm = lfilter([1.0], [1.0, -phi], e)
        m = float(st.modulation[i])
        profile = 1.0 - m + m * np.cos(2 * np.pi * t) if m else 1.0
        x[i] = st.sigma_m[i] * fogm * profile + st.white_m[i] * rng.standard_normal(n_samples)
    spec = segment_psds(x, dt, T1, T2)
    _, dof = segment_dof(spec.n_pairs, spec.frequency, dt, T1, T2)
    return spec.frequency, spec.psd, dof


def quantile_bound(true: np.ndarray, f: np.ndarray, dt: float, exceedance, taus: np.ndarray) -> tuple:
    """Return the tightest FOGM that all but a fraction ``exceedance`` of the stations' true PSDs lie under.

    For each tau of ``taus`` the sigma**2 each station needs is ``max_f true / S_1(f; tau)``
    (``S_1`` the sampled FOGM PSD of unit sigma); the ``1 - exceedance`` quantile of those over
    the stations, then the smallest over tau.

    Parameters
    ----------
    exceedance : float or sequence of float
        One probability, or several (the stations' needs are computed once).

    Returns
    -------
    sigma, tau : float or numpy.ndarray
        m, s (arrays for a sequence of ``exceedance``).
    """
    ex = np.atleast_1d(np.asarray(exceedance, dtype=float))
    ks = np.ceil((1.0 - ex) * true.shape[0]).astype(int) - 1
    s2 = np.empty((len(taus), ex.size))
    for i, tau in enumerate(taus):
        unit = FOGM(1.0, float(tau)).sampled_psd(f, dt)
        need = np.concatenate([np.max(true[j : j + 8192] / unit, axis=1) for j in range(0, true.shape[0], 8192)])
        s2[i] = np.partition(need, np.unique(ks))[ks]
    best = np.argmin(s2, axis=0)
    sigma, tau = np.sqrt(s2[best, np.arange(ex.size)]), np.asarray(taus, dtype=float)[best]
    return (float(sigma[0]), float(tau[0])) if np.ndim(exceedance) == 0 else (sigma, tau)


@dataclass(frozen=True)
class FleetResult:
    """One fitted fleet checked against a law's new stations, per requested level.

    Attributes
    ----------
    levels : tuple of float
        Requested coverages.
    exceedance : numpy.ndarray
        Per level, the share of the new stations whose true PSD lies above the offered bound somewhere.
    sigma_m : numpy.ndarray
        Per level, the offered bound's sigma, m.
    method : tuple of str
        Per level, how the lift was set.
    kappa : float
        The noise correction's factor.
    paper_exceedance, paper_sigma_m : float
        The paper's bound (no lift): its share of new stations above it, and its sigma.
    """

    levels: tuple
    exceedance: np.ndarray
    sigma_m: np.ndarray
    method: tuple
    kappa: float
    paper_exceedance: float
    paper_sigma_m: float


def check_fleet(
    law: Law,
    new_true: np.ndarray,
    levels: tuple,
    rng: np.random.Generator,
    *,
    n_stations: int = 100,
    n_samples: int = 2880,
    dt: float = 900.0,
    T1: float = 3 * 3600.0,
    T2: float = 6 * 3600.0,
    confidence: float = 0.95,
    correct: bool = True,
    tail=None,
) -> FleetResult:
    """Fit a fleet of ``law`` with the run's defaults, calibrate it at each level, check it on ``new_true``.

    The fit is the workflow's (:func:`tropobound.stages.coverage.offered_bound_fit`'s rule, the defaults of
    ``bound``) on the fleet's Eq. 13 estimates; the calibration is :func:`tropobound.stages.coverage.calibrate`
    with the estimates' degrees of freedom (``correct``; else the scores as estimated) and ``tail``
    (``bound.tail``, :class:`~tropobound.config_types.BoundTailSection`; None: the defaults).
    """
    from tropobound.config_types import section
    from tropobound.stages.coverage import calibrate
    from tropobound.stages.fit import offered_fit

    bound = section("bound")
    tail = tail or bound.tail
    st = draw(law, n_stations, rng)
    f, psd, dof = fleet_estimates(st, n_samples, dt, T1, T2, rng)

    def fit(envelope):
        b = offered_fit(envelope, f, dt, bound, False, None)
        return b.model, b.model.sampled_psd(f, dt)

    paper_model, paper_psd = fit(psd.max(axis=0))
    need = np.max(new_true / paper_psd[None, :], axis=1)  # the lift (power ratio) each new station needs
    labels = [f"S{i:03d}" for i in range(n_stations)]
    exc, sig, meth, kappa = [], [], [], 1.0
    for level in levels:
        cal = calibrate(
            psd,
            labels,
            fit,
            f,
            split="station",
            coverage=level,
            confidence=confidence,
            dof=dof if correct else None,
            tail=tail,
        )
        lift = 10 ** (cal.applied_db / 10)
        exc.append(float(np.mean(need > lift)))
        sig.append(float(paper_model.sigma) * np.sqrt(lift))
        meth.append(cal.method)
        kappa = cal.kappa
    return FleetResult(
        tuple(levels),
        np.array(exc),
        np.array(sig),
        tuple(meth),
        kappa,
        float(np.mean(need > 1.0)),
        float(paper_model.sigma),
    )


@dataclass(frozen=True)
class WorkflowFleet:
    """One fleet of a law run through the workflow's stages, with its oracle.

    Attributes
    ----------
    levels : tuple of float
        Requested coverages.
    paper_sigma_m : float
        The fleet bound's sigma with no lift (the paper's bound), m.
    paper_psd : numpy.ndarray
        Its sampled PSD on the Eq. 13 grid, m2/Hz.
    lift_db, oracle_lift_db : numpy.ndarray
        Per level, the lift the calibration applies (NaN where the level is refused), and the oracle's: the
        same calibration on the held-out units' *true* scores (their true windowed PSDs against the bounds they
        were scored against), dB.
    method, oracle_method : tuple of str
        Per level, how the lift was set (``"refused"``: a ConfigError).
    kappa : float
        The noise correction's factor.
    units : tuple of str
        The held-out units (stations).
    refitted : numpy.ndarray
        Per unit, whether it sets the envelope (its score is against the bound refitted without it).
    score_db, corrected_db, true_db : numpy.ndarray
        Per held-out unit: its score as estimated, as the calibration takes it (corrected), and its true score, dB.
    segments : float
        Mean non-fault segments per station.
    """

    levels: tuple
    paper_sigma_m: float
    paper_psd: np.ndarray
    lift_db: np.ndarray
    oracle_lift_db: np.ndarray
    method: tuple
    oracle_method: tuple
    kappa: float
    units: tuple
    refitted: np.ndarray
    score_db: np.ndarray
    corrected_db: np.ndarray
    true_db: np.ndarray
    segments: float

    def need_db(self, new_true: np.ndarray, chunk: int = 8192) -> np.ndarray:
        """Per new station (true PSDs on the Eq. 13 grid, m2/Hz), the lift of the fleet bound it needs, dB.

        The realised exceedance of a lift ``L`` is ``mean(need_db > L)``.
        """
        parts = [np.max(new_true[i : i + chunk] / self.paper_psd, axis=1) for i in range(0, len(new_true), chunk)]
        return 10.0 * np.log10(np.concatenate(parts))

    def sigma_m(self, lift_db: np.ndarray) -> np.ndarray:
        """Return the lifted bound's sigma, m: the paper's times ``10**(lift / 20)`` (a lift scales the PSD)."""
        return self.paper_sigma_m * 10 ** (np.asarray(lift_db, dtype=float) / 20.0)


def workflow_fleet(
    law: Law,
    levels: tuple,
    seed: int,
    *,
    n_stations: int = 100,
    days: float | None = None,
    config: dict | None = None,
) -> WorkflowFleet:
    """Draw a fleet of ``law`` as the default fleet generator does and calibrate it by the workflow's stages.

    The series are :func:`~tropobound.synthetic.fleet.generate_fleet`'s (a year at 5 min by default, its gaps and
    outages) with the law's parameters (:func:`fleet_parameters`); validation, segmentation, classification and the
    Eq. 13 estimates are :func:`tropobound.api.fleet_spectra`'s, the held-out units and their calibration
    :func:`~tropobound.stages.coverage.calibrate_fleet`'s (settings ``config`` over the defaults), and every other
    level is :func:`~tropobound.stages.coverage.lift_at` on the same units. The oracle is ``lift_at``
    on the units' true scores (:func:`tropobound.synthetic.population.windowed_truth` over the record).
    """
    from tropobound.api import fleet_spectra
    from tropobound.config import settings
    from tropobound.config_types import section
    from tropobound.stages.coverage import calibrate_fleet, held_out_envelopes, offered_bound_fit
    from tropobound.synthetic.fleet import generate_fleet

    cfg = section("", settings(config or {}))
    st = draw(law, n_stations, np.random.default_rng(seed))
    ds, truth = generate_fleet(seed, n_stations, days=days, parameters=fleet_parameters(st), storm_station=None)
    ds, spectra = fleet_spectra(ds, cfg)
    dt = float(ds.attrs["sample_interval_s"])
    h = held_out_envelopes(spectra, ds["time"].values[0])
    cal = calibrate_fleet([h], dt, cfg.bound, by_year=cfg.coverage.by_year)
    eq13 = h["constraint_grid"].values.astype(str) == "eq13"
    paper, paper_psd = offered_bound_fit(h, dt, cfg.bound)(
        np.maximum(h["held_out_envelope"].values.max(axis=(0, 1)), 0)
    )
    days_kept = float((ds["time"].values[-1] - ds["time"].values[0]) / np.timedelta64(1, "D"))
    true_db = _true_scores(cal.units, {t.station: t for t in truth}, paper_psd, eq13, dt, cfg, days_kept)
    oracle = [dataclasses.replace(u, corrected_db=t) for u, t in zip(cal.units, true_db)]
    est = [_lift(cal.units, lv, cfg.bound) for lv in levels]
    orc = [_lift(oracle, lv, cfg.bound) for lv in levels]
    return WorkflowFleet(
        levels=tuple(levels),
        paper_sigma_m=float(paper.sigma),
        paper_psd=paper_psd[eq13],
        lift_db=np.array([e[0] for e in est]),
        oracle_lift_db=np.array([o[0] for o in orc]),
        method=tuple(e[1] for e in est),
        oracle_method=tuple(o[1] for o in orc),
        kappa=cal.kappa,
        units=tuple(u.unit for u in cal.units),
        refitted=np.array([u.sets_envelope for u in cal.units]),
        score_db=np.array([u.score_db for u in cal.units]),
        corrected_db=np.array([u.calibration_db for u in cal.units]),
        true_db=true_db,
        segments=float(np.mean([int(s["in_envelope"].values.sum()) for s in spectra])),
    )


def _true_scores(
    units, truth: dict, paper_psd: np.ndarray, eq13: np.ndarray, dt: float, cfg, days: float
) -> np.ndarray:
    """Return each held-out unit's true score: its true windowed PSD against the bound it was scored against, dB.

    On the Eq. 13 constraints (a true PSD has no periodogram limit); the truth at the station's largest sigma
    over the record (:func:`~tropobound.synthetic.population.windowed_truth`).
    """
    from tropobound.synthetic.population import windowed_truth

    out = []
    for u in units:
        b = (u.bound if u.sets_envelope else paper_psd)[eq13]
        true = windowed_truth(truth[u.unit], dt, cfg.window.T1_s, cfg.window.T2_s, days, cfg.psd.pad_factor)
        out.append(float(np.max(10.0 * np.log10(true / b))))
    return np.array(out)


def _lift(units, level: float, bound) -> tuple[float, str]:
    """Return the lift (dB) and method that ``lift_at`` gives at ``level`` (NaN and ``"refused"``: a ConfigError)."""
    from tropobound.errors import ConfigError
    from tropobound.stages.coverage import lift_at

    try:
        c = lift_at(units, level, confidence=bound.confidence, tail=bound.tail)
    except ConfigError:
        return float("nan"), "refused"
    return c.applied_db, c.method
