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
        need = np.max(true / FOGM(1.0, float(tau)).sampled_psd(f, dt)[None, :], axis=1)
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
