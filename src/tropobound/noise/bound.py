"""FOGM model whose PSD bounds the envelope at every frequency (paper, Eq. 6, 18-19).

The bound is fitted and checked on the *sampled* (aliased) PSD of the FOGM,
``FOGM.sampled_psd(f, dt)``, because the envelope is estimated from data
sampled every ``dt`` and the Kalman filter that uses the model runs at that
interval (its ``phi``, ``q`` reproduce exactly that sampled process).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from tropobound.errors import BoundViolation
from tropobound.noise.models import FOGM, RandomWalk, SpectralLine, SumModel, WhiteNoise

__all__ = [
    "TAU_CRITERIA",
    "min_sigma",
    "frontier",
    "margins_db",
    "check_bound",
    "BoundFit",
    "fit_fogm",
    "COMPOSITE_COMPONENTS",
    "composite_columns",
    "composite_lp",
    "CompositeFit",
    "composite_variance",
    "fit_composite",
]

TAU_CRITERIA = ("min_sigma", "min_log_excess", "fixed")


def _unit_psd(f: np.ndarray, tau: float, dt: float) -> np.ndarray:
    return FOGM(1.0, tau).sampled_psd(f, dt)


def min_sigma(envelope: npt.ArrayLike, f: npt.ArrayLike, dt: float, tau: float) -> float:
    """Smallest sigma (m) such that ``FOGM(sigma, tau).sampled_psd(f, dt) >= envelope`` on the grid.

    The PSD is linear in ``sigma**2``, so the answer is
    ``sqrt(max_f envelope(f) / g_tau(f))`` with ``g_tau`` the unit-variance
    PSD, nudged up by ulps until the inequality holds in floating point.
    Frequencies where the envelope is <= 0 constrain nothing.
    """
    env = np.asarray(envelope, dtype=float)
    f = np.asarray(f, dtype=float)
    g = _unit_psd(f, tau, dt)
    s2 = max(float(np.max(env / g)), 0.0)
    sigma = float(np.sqrt(s2))
    for _ in range(64):
        if np.all(FOGM(sigma, tau).sampled_psd(f, dt) >= env):
            return sigma
        sigma = float(np.nextafter(sigma, np.inf))
    raise BoundViolation("could not reach the envelope in floating point")  # pragma: no cover


def frontier(envelope: npt.ArrayLike, f: npt.ArrayLike, dt: float, taus: npt.ArrayLike) -> np.ndarray:
    """Smallest bounding sigma (m) for each correlation time in ``taus`` (s)."""
    return np.array([min_sigma(envelope, f, dt, float(t)) for t in np.asarray(taus, dtype=float)])


def margins_db(model_psd: npt.ArrayLike, envelope: npt.ArrayLike) -> np.ndarray:
    """``10 log10(model / envelope)`` per frequency, dB; ``+inf`` where the envelope is <= 0."""
    m = np.asarray(model_psd, dtype=float)
    e = np.asarray(envelope, dtype=float)
    out = np.full(e.shape, np.inf)
    pos = e > 0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        out[pos] = 10.0 * np.log10(m[pos] / e[pos])
    out[pos & ~(m > 0)] = -np.inf
    return out


def check_bound(model_psd: npt.ArrayLike, envelope: npt.ArrayLike, f: npt.ArrayLike) -> tuple[float, float]:
    """Verify ``model >= envelope`` at every grid frequency (Eq. 19).

    Returns
    -------
    min_margin_db : float
        Smallest margin, dB (0 where the bound touches the envelope).
    at_frequency : float
        Frequency of that margin, Hz.

    Raises
    ------
    BoundViolation
        If the model lies below the envelope at any frequency; the message
        names the worst frequency and its deficit.
    """
    m = np.asarray(model_psd, dtype=float)
    e = np.asarray(envelope, dtype=float)
    f = np.asarray(f, dtype=float)
    below = m < e
    marg = margins_db(m, e)
    i = int(np.argmin(marg))
    if below.any():
        j = int(np.argmax(np.where(below, e - m, -np.inf)))
        raise BoundViolation(
            f"model PSD below the envelope at {int(below.sum())} of {f.size} frequencies; "
            f"worst at {f[j]:.6g} Hz: model {m[j]:.6g} < envelope {e[j]:.6g} m2/Hz ({marg[j]:.3g} dB)"
        )
    return float(marg[i]), float(f[i])


@dataclass(frozen=True)
class BoundFit:
    """A fitted FOGM bound and the (tau, smallest sigma) frontier it was chosen from."""

    sigma: float
    tau: float
    criterion: str
    min_margin_db: float
    margin_frequency: float
    frontier_tau: np.ndarray
    frontier_sigma: np.ndarray

    @property
    def model(self) -> FOGM:
        """The bound as a :class:`~tropobound.noise.models.FOGM`."""
        return FOGM(self.sigma, self.tau)


def _log_excess(env: np.ndarray, f: np.ndarray, dt: float, tau: float) -> float:
    s = min_sigma(env, f, dt, tau)
    pos = env > 0
    return float(np.mean(np.log10(FOGM(s, tau).sampled_psd(f[pos], dt) / env[pos])))


def fit_fogm(
    envelope: npt.ArrayLike,
    f: npt.ArrayLike,
    dt: float,
    *,
    criterion: str = "min_sigma",
    tau: float | None = None,
    tau_grid: npt.ArrayLike | None = None,
) -> BoundFit:
    """Fit the tightest FOGM bound of an envelope and check it.

    Parameters
    ----------
    envelope : array_like
        Two-sided PSD envelope, m^2/Hz, on ``f``.
    f : array_like
        Frequency grid, Hz (0 to Nyquist).
    dt : float
        Sample interval of the data and of the filter, s.
    criterion : {"min_sigma", "min_log_excess", "fixed"}
        How tau is chosen on the frontier. ``"min_sigma"`` (default): the
        frontier point of smallest sigma, i.e. the bounding FOGM of least
        variance, which directly minimises the filter's predicted variance
        for measurements averaged over long times. ``"min_log_excess"``: the
        point whose PSD is closest to the envelope on average in dB over the
        grid (tightest in shape). ``"fixed"``: use ``tau`` as given.
    tau : float, optional
        Correlation time, s, for ``criterion="fixed"``.
    tau_grid : array_like, optional
        Correlation times, s, of the exported frontier; default 200 values
        log-spaced from ``2 dt`` to ``1e3 / f[1]``.

    Returns
    -------
    BoundFit

    Raises
    ------
    BoundViolation
        If the final model does not bound the envelope at every frequency.
    """
    env = np.asarray(envelope, dtype=float)
    f = np.asarray(f, dtype=float)
    if criterion not in TAU_CRITERIA:
        raise ValueError(f"unknown tau criterion {criterion!r}; choose from {TAU_CRITERIA}")
    if not np.any(env > 0):
        raise ValueError("the envelope is nowhere positive: nothing to bound")
    if tau_grid is None:
        tau_grid = np.geomspace(2 * dt, 1e3 / f[1], 200)
    taus = np.asarray(tau_grid, dtype=float)
    sig = frontier(env, f, dt, taus)
    if criterion == "fixed":
        if tau is None or not tau > 0:
            raise ValueError("criterion 'fixed' needs a positive tau (s)")
        best_tau = float(tau)
    else:
        if criterion == "min_sigma":
            obj = lambda t: min_sigma(env, f, dt, t)  # noqa: E731
            vals = sig
        else:
            obj = lambda t: _log_excess(env, f, dt, t)  # noqa: E731
            vals = np.array([_log_excess(env, f, dt, t) for t in taus])
        i = int(np.argmin(vals))
        lo, hi = taus[max(i - 1, 0)], taus[min(i + 1, taus.size - 1)]
        from scipy.optimize import minimize_scalar  # here: a fit read back from the cache does not import it

        res = minimize_scalar(
            lambda lt: obj(float(np.exp(lt))),
            bounds=(np.log(lo), np.log(hi)),
            method="bounded",
            options={"xatol": 1e-6},
        )
        best_tau = float(np.exp(res.x)) if res.fun <= vals[i] else float(taus[i])
    best_sigma = min_sigma(env, f, dt, best_tau)
    margin, at = check_bound(FOGM(best_sigma, best_tau).sampled_psd(f, dt), env, f)
    return BoundFit(best_sigma, best_tau, criterion, margin, at, taus, sig)


#: The components of a composite bound, in the order of the linear program's unknowns.
COMPOSITE_COMPONENTS = ("white", "fogm", "random_walk")


def composite_columns(
    f: npt.ArrayLike,
    dt: float,
    tau_g: float,
    components: tuple[str, ...] = COMPOSITE_COMPONENTS,
    lines: tuple[tuple[float, float], ...] = (),
) -> np.ndarray:
    """Return unit sampled PSDs of Eq. 26's components on ``f``: white level 1, FOGM sigma 1, random walk K 1.

    The composite ``level + sigma_G**2 FOGM(1, tau_G) + K**2 RW(1)`` is
    linear in ``x = (level, sigma_G**2, K**2)``: ``A @ x``. ``components``
    picks the columns (e.g. ``("white", "fogm")`` for a FOGM + white bound);
    each ``(f0, zeta)`` of ``lines`` adds the column of a unit
    :class:`~tropobound.noise.models.SpectralLine`, whose unknown is its variance.
    """
    f = np.asarray(f, dtype=float)
    unit = {
        "white": lambda: np.ones_like(f),
        "fogm": lambda: FOGM(1.0, tau_g).sampled_psd(f, dt),
        "random_walk": lambda: RandomWalk(1.0).sampled_psd(f, dt),
    }
    unknown = set(components) - set(unit)
    if unknown or not components:
        raise ValueError(f"composite components must be taken from {COMPOSITE_COMPONENTS}, not {components}")
    cols = [unit[c]() for c in components] + [SpectralLine(1.0, f0, z).sampled_psd(f, dt) for f0, z in lines]
    return np.column_stack(cols)


def composite_lp(
    envelope: npt.ArrayLike,
    f: npt.ArrayLike,
    dt: float,
    tau_g: float,
    components: tuple[str, ...] = COMPOSITE_COMPONENTS,
    lines: tuple[tuple[float, float], ...] = (),
) -> tuple[np.ndarray, float]:
    """Return the tightest white + FOGM + random-walk bound of an envelope for one FOGM correlation time.

    Solves (scipy.optimize.linprog, HiGHS)

        minimise   mean_j  S(f_j) / E(f_j)          (the mean ratio of bound to envelope)
        subject to S(f_j) >= E(f_j) for every j,  level, sigma_G**2, K**2 >= 0,

    where ``S = A @ x`` (:func:`composite_columns`, the columns of
    ``components``). Rows are scaled by the envelope and columns by their
    largest entry, so the program is well conditioned across the ten decades
    an IMU PSD spans. The program is solved by constraint generation: on a
    subset of the frequencies first, then with the constraints the solution
    breaks added, until it meets all of them; its optimum is then the full
    program's (a relaxation's optimum that is feasible for the full program
    is optimal for it), found with a few small programs instead of one with
    every frequency. The solver's solution is then scaled up, if need be,
    until it meets every constraint exactly in floating point, plus a
    relative 1e-12 so that it still does when the sum is evaluated another
    way (e.g. from sigma_G and K).

    Returns
    -------
    x : numpy.ndarray
        The unknowns of ``components``: ``(level, sigma_G**2, K**2)`` by
        default, two-sided u**2/Hz, u**2, u**2/s; then each line's variance, u**2.
    objective : float
        The mean ratio (>= 1; 1 would be the envelope itself).
    """
    x, objective, _ = _composite_program(envelope, f, dt, tau_g, components, lines)
    return x, objective


#: Frequencies the constraint generation of :func:`composite_lp` starts from (evenly spaced in index), and the most
#: broken constraints it adds per round.
LP_START_ROWS, LP_ADDED_ROWS = 32, 8


def _composite_program(
    envelope: npt.ArrayLike,
    f: npt.ArrayLike,
    dt: float,
    tau_g: float,
    components: tuple[str, ...],
    lines: tuple[tuple[float, float], ...],
    start: np.ndarray | None = None,
) -> tuple[np.ndarray, float, np.ndarray]:
    """:func:`composite_lp`, its constraint generation started from the rows ``start`` too.

    Returns ``x``, the objective, and the rows that bind at the solution (where the next tau of a scan starts).
    """
    env = np.asarray(envelope, dtype=float)
    f = np.asarray(f, dtype=float)
    keep = env > 0
    cols = composite_columns(f[keep], dt, tau_g, components, lines)
    A = cols / env[keep, None]
    scale = 1.0 / A.max(axis=0)
    As = A * scale
    m, n = As.shape
    from scipy.optimize import linprog  # here: a fit read back from the cache does not import it

    spread = np.linspace(0, m - 1, min(LP_START_ROWS, m))
    rows = np.unique(np.r_[spread, As.argmin(axis=0), [] if start is None else start]).astype(int)
    while True:
        res = linprog(As.mean(axis=0), A_ub=-As[rows], b_ub=-np.ones(rows.size), bounds=[(0, None)] * n, method="highs")
        if res.status != 0:
            raise BoundViolation(f"no {' + '.join(components)} bound found at tau_G = {tau_g:g} s: {res.message}")
        slack = As @ np.maximum(res.x, 0.0) - 1.0
        broken = np.setdiff1d(np.flatnonzero(slack < -1e-9), rows)  # the program's own rows hold to its tolerance
        if broken.size == 0:
            break
        rows = np.union1d(rows, broken[np.argsort(slack[broken])[:LP_ADDED_ROWS]])
    x = np.maximum(res.x, 0.0) * scale
    # raised to meet every constraint, with 1e-12 to spare for the rounding of other ways of evaluating the sum
    S = cols @ x
    x = x * max(1.0, float(np.max(env[keep] / S))) * (1.0 + 1e-12)
    return x, float((A @ x).mean()), rows[slack[rows] < 1e-6]


def composite_variance(level: npt.ArrayLike, sigma_g: npt.ArrayLike, lines_var: npt.ArrayLike, dt: float):
    """Return a composite bound's variance of one sample, its random walk aside.

    ``level / dt + sigma_G**2`` plus the lines' variances ``lines_var``, u**2 (elementwise over scan points).
    """
    return np.asarray(level) / dt + np.asarray(sigma_g) ** 2 + np.asarray(lines_var)


@dataclass(frozen=True)
class CompositeFit:
    """A white + FOGM + random-walk bound (Eq. 26) and the feasible set it was chosen from."""

    level: float  # two-sided white PSD, u**2/Hz (Table 1's N0/2)
    sigma_g: float
    tau_g: float
    K: float
    objective: float
    min_margin_db: float
    margin_frequency: float
    feasible: np.ndarray  # structured: tau_g_s, level, sigma_g, K, objective
    components: tuple[str, ...] = COMPOSITE_COMPONENTS
    lines: tuple[SpectralLine, ...] = ()  # narrow lines, each its own term (stages.imu.find_lines)
    without_lines: CompositeFit | None = None  # the same fit without its lines, for what they save

    @property
    def model(self) -> SumModel:
        """The bound as a :class:`SumModel` of the fitted components, then its lines."""
        parts = {
            "white": WhiteNoise(self.level),
            "fogm": FOGM(self.sigma_g, self.tau_g),
            "random_walk": RandomWalk(self.K),
        }
        return SumModel(tuple(parts[c] for c in self.components) + tuple(self.lines))

    def inflated(self, db: float, envelope: npt.ArrayLike, f: npt.ArrayLike, dt: float) -> CompositeFit:
        """Raise every component's power by ``db`` decibels and recheck the margin over ``envelope``.

        ``level`` x g, ``sigma_g`` and ``K`` x sqrt(g), ``g = 10**(db/10)``, tau_G kept; the scan kept.
        """
        if db == 0:
            return self
        g = 10.0 ** (float(db) / 10.0)
        r = np.sqrt(g)
        lines = tuple(SpectralLine(x.sigma * r, x.f0, x.zeta) for x in self.lines)
        base = self.without_lines.inflated(db, envelope, f, dt) if self.without_lines is not None else None
        out = dataclasses.replace(
            self, level=self.level * g, sigma_g=self.sigma_g * r, K=self.K * r, lines=lines, without_lines=base
        )
        margin, at = check_bound(out.model.sampled_psd(np.asarray(f, float), dt), envelope, f)
        return dataclasses.replace(out, min_margin_db=margin, margin_frequency=at)

    def stationary_variance(self, dt: float) -> float:
        """Return the variance a filter designed with the bound predicts for one sample of the sensor error, u**2.

        Before any measurement, its random walk aside (:func:`composite_variance`).
        """
        return float(composite_variance(self.level, self.sigma_g, sum(x.sigma**2 for x in self.lines), dt))

    def discrete(self, dt: float) -> dict:
        """State-space form at ``dt`` (:meth:`SumModel.state_space`), as the model JSON records it.

        ``x[k+1] = Phi x[k] + w[k]``, ``w ~ N(0, Q)``; the sensor error is
        ``H x[k] + v[k]`` with ``v ~ N(0, R)``, ``R = level / dt`` (the white
        part is measurement noise). States: ``fogm_bias`` and, in Eq. 26's
        composite, ``random_walk``.
        """
        d = self.model.state_space(dt)
        return {
            "Phi": d.F.tolist(),
            "Q": d.Q.tolist(),
            "H": d.H.tolist(),
            "R": float(d.R),
            "dt_s": float(dt),
            "states": ["fogm_bias" if s == "fogm" else s for s in d.states],
        }


def fit_composite(
    envelope: npt.ArrayLike,
    f: npt.ArrayLike,
    dt: float,
    tau_grid: npt.ArrayLike,
    components: tuple[str, ...] = COMPOSITE_COMPONENTS,
    lines: tuple[tuple[float, float], ...] = (),
    max_variance: float | None = None,
) -> CompositeFit | None:
    """Scan ``tau_G`` over ``tau_grid``, solve :func:`composite_lp` at each, keep the tightest; check it.

    ``lines``: ``(f0, zeta)`` of narrow lines, each given its own
    :class:`~tropobound.noise.models.SpectralLine` term whose variance the
    programs choose (a line the program gives no power is dropped).
    ``max_variance``: only scan points whose stationary variance
    (:meth:`CompositeFit.stationary_variance`) is below it are eligible; None
    is returned when there is none.

    ``components`` must include ``"fogm"``; ``("white", "fogm")`` fits the
    FOGM + white bound of the tropospheric residuals (``bound.model:
    fogm_white``), the default the white + FOGM + random-walk bound of Eq. 26.

    Every tau_G yields a feasible bound (white noise alone can always be
    raised to the envelope's peak), so the whole scan is the exported
    feasible set; the chosen point minimises the stated objective (the mean
    ratio of bound to envelope over the grid).

    Raises
    ------
    BoundViolation
        If the chosen model does not bound the envelope at every frequency.
    """
    env = np.asarray(envelope, dtype=float)
    f = np.asarray(f, dtype=float)
    if "fogm" not in components:
        raise ValueError(f"a scan over tau_G needs a FOGM component, not {components}")
    rows, line_vars, active = [], [], None
    for t in np.asarray(tau_grid, dtype=float):
        x, obj, active = _composite_program(env, f, dt, float(t), components, lines, active)  # from the last tau's
        v = dict(zip(components, x))
        rows.append((float(t), v.get("white", 0.0), np.sqrt(v["fogm"]), np.sqrt(v.get("random_walk", 0.0)), obj))
        line_vars.append(x[len(components) :])
    feas = np.array(
        rows, dtype=[("tau_g_s", float), ("level", float), ("sigma_g", float), ("K", float), ("objective", float)]
    )
    objective = feas["objective"].copy()
    if max_variance is not None:
        var = composite_variance(feas["level"], feas["sigma_g"], np.array([np.sum(v) for v in line_vars]), dt)
        objective[var >= max_variance] = np.inf
        if not np.isfinite(objective).any():
            return None
    k = int(np.argmin(objective))
    b = feas[k]
    terms = tuple(SpectralLine(float(np.sqrt(v)), f0, z) for (f0, z), v in zip(lines, line_vars[k]) if v > 0)
    fit = CompositeFit(
        float(b["level"]),
        float(b["sigma_g"]),
        float(b["tau_g_s"]),
        float(b["K"]),
        float(b["objective"]),
        0.0,
        0.0,
        feas,
        tuple(components),
        terms,
    )
    margin, at = check_bound(fit.model.sampled_psd(f, dt), env, f)
    return dataclasses.replace(fit, min_margin_db=margin, margin_frequency=at)
