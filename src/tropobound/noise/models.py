"""PSD models of the paper's Table 1, continuous and sampled, and their state-space forms.

All PSDs are two-sided, in u**2/Hz where u is the unit of the process (m for
tropospheric residuals, m/s**2 for accelerometer errors). ``psd(f)`` is the
continuous-time PSD; ``sampled_psd(f, dt)`` is the PSD of the process sampled
every ``dt`` seconds, i.e. the aliased sum ``sum_n psd(f + n/dt)`` on
``|f| <= 1/(2 dt)``, which is what a discrete-time estimate of sampled data
and a discrete-time Kalman filter both see.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla

__all__ = [
    "TWO_PI",
    "fogm_discrete",
    "DiscreteModel",
    "NoiseModel",
    "FOGM",
    "WhiteNoise",
    "RandomWalk",
    "Flicker",
    "SpectralLine",
    "SumModel",
    "model_components",
    "model_from_components",
    "scaled",
    "without_null_parts",
]

TWO_PI = 2.0 * np.pi


def fogm_discrete(sigma: float, tau: float, dt: float) -> tuple[float, float]:
    """Exact discretisation of a FOGM process.

    ``x[k+1] = phi x[k] + w[k]``, ``w ~ N(0, q)``.

    Parameters
    ----------
    sigma : float
        Steady-state standard deviation, u.
    tau : float
        Correlation time, s.
    dt : float
        Sample interval, s.

    Returns
    -------
    phi : float
        ``exp(-dt/tau)``.
    q : float
        Process-noise variance ``sigma**2 (1 - phi**2)``, u**2.
    """
    phi = float(np.exp(-dt / tau))
    return phi, float(sigma**2 * -np.expm1(-2.0 * dt / tau))


@dataclass(frozen=True)
class DiscreteModel:
    """State-space form of a noise model at a sample interval: what a Kalman filter is designed with.

    ``s[k+1] = F s[k] + w[k]``, ``w ~ N(0, Q)``; the process is ``y[k] = H s[k] + v[k]``
    with ``v`` white of variance ``R`` (the model's white part, u**2). ``P0`` is the
    covariance of ``s[0]``: stationary for stable states, zero for random walks
    (which start at 0).

    Attributes
    ----------
    F, Q, P0 : numpy.ndarray
        (k x k); ``k = 0`` for white noise alone.
    H : numpy.ndarray
        (1 x k).
    R : float
        Variance of the white part of one sample, u**2.
    states : tuple of str
        Names of the k states.
    """

    F: np.ndarray
    Q: np.ndarray
    H: np.ndarray
    R: float
    P0: np.ndarray
    states: tuple = ()

    @property
    def n(self) -> int:
        """The number of states."""
        return self.F.shape[0]


def _one_state(phi: float, q: float, p0: float, name: str) -> DiscreteModel:
    return DiscreteModel(np.array([[phi]]), np.array([[q]]), np.ones((1, 1)), 0.0, np.array([[p0]]), (name,))


@runtime_checkable
class NoiseModel(Protocol):
    """What the fit, the Kalman check, the Allan conversion and the reports use of a noise model.

    ``psd(f)`` and ``sampled_psd(f, dt)`` are two-sided, u**2/Hz (module
    docstring); ``state_space(dt)`` is the :class:`DiscreteModel` whose sampled
    process has exactly ``sampled_psd(f, dt)`` (models without a
    finite-dimensional form, such as flicker noise, raise ``TypeError``).
    """

    def psd(self, f: npt.ArrayLike) -> np.ndarray:
        """Return the continuous two-sided PSD at ``f`` (Hz), (units)**2/Hz."""

    def sampled_psd(self, f: npt.ArrayLike, dt: float) -> np.ndarray:
        """Return the PSD of the process sampled every ``dt`` seconds, aliasing included, at ``f`` (Hz)."""

    def state_space(self, dt: float) -> DiscreteModel:
        """Return the exact discrete-time state-space form at step ``dt`` (s)."""


@dataclass(frozen=True)
class FOGM:
    """First-order Gauss-Markov process (Table 1).

    Parameters
    ----------
    sigma : float
        Standard deviation, u.
    tau : float
        Correlation time, s.
    """

    sigma: float
    tau: float

    def acf(self, lag: npt.ArrayLike) -> np.ndarray:
        """``sigma**2 exp(-|lag|/tau)``, u**2; ``lag`` in s."""
        return self.sigma**2 * np.exp(-np.abs(np.asarray(lag, dtype=float)) / self.tau)

    def psd(self, f: npt.ArrayLike) -> np.ndarray:
        """``2 sigma**2 tau / (1 + (2 pi f tau)**2)``, u**2/Hz (Table 1)."""
        f = np.asarray(f, dtype=float)
        return 2.0 * self.sigma**2 * self.tau / (1.0 + (TWO_PI * f * self.tau) ** 2)

    def sampled_psd(self, f: npt.ArrayLike, dt: float) -> np.ndarray:
        """PSD of the sampled FOGM (an AR(1)), exactly the aliased sum of :meth:`psd`.

        ``dt sigma**2 (1 - phi**2) / (1 - 2 phi cos(2 pi f dt) + phi**2)``, with
        the denominator written ``(1 - phi)**2 + 4 phi sin(pi f dt)**2`` so it
        keeps its digits when ``phi`` is close to 1 (``tau >> dt``).
        """
        f = np.asarray(f, dtype=float)
        phi, q = fogm_discrete(self.sigma, self.tau, dt)
        return dt * q / (np.expm1(-dt / self.tau) ** 2 + 4.0 * phi * np.sin(np.pi * f * dt) ** 2)

    def discrete(self, dt: float) -> tuple[float, float]:
        """State-space parameters ``(phi, q)`` at sample interval ``dt`` (:func:`fogm_discrete`)."""
        return fogm_discrete(self.sigma, self.tau, dt)

    def state_space(self, dt: float) -> DiscreteModel:
        """One stationary state, ``P0 = sigma**2``."""
        phi, q = self.discrete(dt)
        return _one_state(phi, q, self.sigma**2, "fogm")


@dataclass(frozen=True)
class WhiteNoise:
    """White noise of two-sided PSD ``level`` (u**2/Hz); Table 1 writes it ``N0/2``.

    The sampled form is the discrete white sequence of variance ``level/dt``
    (ideal anti-alias averaging over each sample interval), whose PSD is the
    same flat ``level``.
    """

    level: float

    @classmethod
    def from_n0(cls, n0: float) -> WhiteNoise:
        """From Table 1's parameter ``N0`` (PSD ``N0/2``)."""
        return cls(level=n0 / 2.0)

    def psd(self, f: npt.ArrayLike) -> np.ndarray:
        """Return the flat PSD ``level`` at every ``f``."""
        return np.full(np.shape(f), float(self.level))

    def sampled_psd(self, f: npt.ArrayLike, dt: float) -> np.ndarray:
        """Return the sampled PSD: the continuous one (white noise is its own sampled form)."""
        return self.psd(f)

    def variance(self, dt: float) -> float:
        """Variance of one sample, u**2."""
        return self.level / dt

    def state_space(self, dt: float) -> DiscreteModel:
        """No state: the white sequence is the ``R`` part, ``level / dt``."""
        z = np.zeros((0, 0))
        return DiscreteModel(z, z, np.zeros((1, 0)), self.variance(dt), z, ())


@dataclass(frozen=True)
class RandomWalk:
    """Random walk of PSD ``(K / (2 pi f))**2`` (Table 1); the walk's derivative has PSD ``K**2``.

    Sampled form: the increments over ``dt`` have variance ``K**2 dt`` and the
    aliased sum is ``K**2 dt**2 / (4 sin(pi f dt)**2)``.
    """

    K: float

    def psd(self, f: npt.ArrayLike) -> np.ndarray:
        """Return the random walk's PSD ``(K / (2 pi f))**2`` at ``f`` (Hz); infinite at 0."""
        f = np.asarray(f, dtype=float)
        with np.errstate(divide="ignore"):
            return (self.K / (TWO_PI * f)) ** 2

    def sampled_psd(self, f: npt.ArrayLike, dt: float) -> np.ndarray:
        """Return the sampled random walk's PSD ``(K dt)**2 / (4 sin(pi f dt)**2)`` at ``f`` (Hz)."""
        f = np.asarray(f, dtype=float)
        with np.errstate(divide="ignore"):
            return (self.K * dt) ** 2 / (4.0 * np.sin(np.pi * f * dt) ** 2)

    def discrete(self, dt: float) -> tuple[float, float]:
        """``(phi, q) = (1, K**2 dt)``."""
        return 1.0, float(self.K**2 * dt)

    def state_space(self, dt: float) -> DiscreteModel:
        """One state starting at 0."""
        phi, q = self.discrete(dt)
        return _one_state(phi, q, 0.0, "random_walk")


@dataclass(frozen=True)
class Flicker:
    """Flicker (1/f) noise of PSD ``sigma_F**2 / (2 pi |f|)`` (Table 1).

    Its aliased sum diverges (a harmonic series), so there is no exact
    sampled form; ``sampled_psd`` is the band-limited PSD, i.e. the data are
    assumed anti-alias filtered at Nyquist. Flicker noise has no
    finite-dimensional state-space form (Brown & Hwang 2012): it is bounded by
    other models (Section 5.2), not used in a filter.
    """

    sigma_f: float

    def psd(self, f: npt.ArrayLike) -> np.ndarray:
        """Return the flicker PSD ``sigma_f**2 / (2 pi |f|)`` at ``f`` (Hz); infinite at 0."""
        f = np.abs(np.asarray(f, dtype=float))
        with np.errstate(divide="ignore"):
            return self.sigma_f**2 / (TWO_PI * f)

    def sampled_psd(self, f: npt.ArrayLike, dt: float) -> np.ndarray:
        """Return the sampled PSD: the continuous one (flicker noise has no exact sampled form)."""
        return self.psd(f)

    def state_space(self, dt: float) -> DiscreteModel:
        """Refuse: flicker noise has no finite-dimensional state-space form (bound it, Section 5.2)."""
        raise TypeError("flicker noise has no finite-dimensional state-space form: bound it (Section 5.2)")


@dataclass(frozen=True)
class SpectralLine:
    """A narrow spectral line: a second-order Gauss-Markov process (a damped oscillator driven by white noise).

    ``x'' + 2 zeta w0 x' + w0**2 x = w``, ``w0 = 2 pi f0``, ``w`` white of two-sided PSD
    ``q = 4 zeta w0**3 sigma**2``, so that the variance of ``x`` is ``sigma**2``:

    ``psd(f) = q / ((w0**2 - w**2)**2 + (2 zeta w0 w)**2)``, ``w = 2 pi f``,

    peaked at ``f0`` with a half-power width of about ``2 zeta f0`` (Hz) when ``zeta`` is small. Its two
    states (the line and its rate) are what a Kalman filter carries for it, as it carries one for a FOGM.

    Parameters
    ----------
    sigma : float
        Standard deviation, u.
    f0 : float
        Natural frequency, Hz.
    zeta : float
        Damping ratio, in (0, 1).
    """

    sigma: float
    f0: float
    zeta: float

    def __post_init__(self) -> None:
        """Refuse a line without ``f0 > 0``, ``0 < zeta < 1`` and ``sigma >= 0``."""
        if not (self.f0 > 0 and 0 < self.zeta < 1 and self.sigma >= 0):
            raise ValueError(f"a spectral line needs f0 > 0, 0 < zeta < 1, sigma >= 0; got {self}")

    @property
    def _w0(self) -> float:
        return TWO_PI * self.f0

    @property
    def q(self) -> float:
        """Two-sided PSD of the driving white noise, u**2 s**-3."""
        return 4.0 * self.zeta * self._w0**3 * self.sigma**2

    def psd(self, f: npt.ArrayLike) -> np.ndarray:
        """Return the line's PSD at ``f`` (Hz): a second-order resonance at ``f0`` with damping ``zeta``."""
        w = TWO_PI * np.asarray(f, dtype=float)
        return self.q / ((self._w0**2 - w**2) ** 2 + (2.0 * self.zeta * self._w0 * w) ** 2)

    def state_space(self, dt: float) -> DiscreteModel:
        """Exact discretisation.

        ``F = expm(A dt)``, ``Q`` by Van Loan's method, ``P0`` stationary (``diag(sigma**2, w0**2 sigma**2)``: the line
        and its rate are uncorrelated).
        """
        w0, z = self._w0, self.zeta
        A = np.array([[0.0, 1.0], [-(w0**2), -2.0 * z * w0]])
        Bq = np.array([[0.0, 0.0], [0.0, self.q]])
        M = sla.expm(np.block([[-A, Bq], [np.zeros((2, 2)), A.T]]) * dt)
        F = M[2:, 2:].T
        Q = F @ M[:2, 2:]
        Q = 0.5 * (Q + Q.T)
        P0 = np.diag([self.sigma**2, (w0 * self.sigma) ** 2])
        return DiscreteModel(F, Q, np.array([[1.0, 0.0]]), 0.0, P0, ("line", "line_rate"))

    def sampled_psd(self, f: npt.ArrayLike, dt: float) -> np.ndarray:
        """PSD of the sampled line (an ARMA(2, 1)), exactly the aliased sum of :meth:`psd`.

        ``dt H (zI - F)^-1 Q (zI - F)^-H H^T`` on the unit circle, ``z = exp(2 pi i f dt)``.
        """
        d = self.state_space(dt)
        z = np.exp(2j * np.pi * np.asarray(f, dtype=float) * dt)
        (a, b), (c, e) = d.F
        det = (z - a) * (z - e) - b * c
        g = np.stack([(z - e) / det, b / det], axis=-1)  # H (zI - F)^-1 = first row of the inverse
        return dt * np.real(np.einsum("...i,ij,...j->...", g, d.Q, np.conj(g)))


@dataclass(frozen=True)
class SumModel:
    """Sum of independent components (e.g. Eq. 26: white + FOGM + random walk)."""

    components: tuple = field(default_factory=tuple)

    def psd(self, f: npt.ArrayLike) -> np.ndarray:
        """Return the sum of the components' PSDs at ``f`` (Hz)."""
        return sum((c.psd(f) for c in self.components), np.zeros(np.shape(f)))

    def sampled_psd(self, f: npt.ArrayLike, dt: float) -> np.ndarray:
        """Return the sum of the components' sampled PSDs at ``f`` (Hz)."""
        return sum((c.sampled_psd(f, dt) for c in self.components), np.zeros(np.shape(f)))

    def state_space(self, dt: float) -> DiscreteModel:
        """Return the components' states side by side (block diagonal), their white parts summed."""
        parts = [c.state_space(dt) for c in self.components]
        return DiscreteModel(
            sla.block_diag(*[p.F for p in parts]).reshape(sum(p.n for p in parts), -1),
            sla.block_diag(*[p.Q for p in parts]).reshape(sum(p.n for p in parts), -1),
            np.hstack([p.H for p in parts]).reshape(1, -1),
            float(sum(p.R for p in parts)),
            sla.block_diag(*[p.P0 for p in parts]).reshape(sum(p.n for p in parts), -1),
            tuple(name for p in parts for name in p.states),
        )


#: Record keys of each kind of component, and the units of their parameters.
_KINDS = {
    "fogm": (FOGM, {"sigma": "u", "tau": "s"}),
    "white": (WhiteNoise, {"level": "u2 Hz-1 (two-sided)"}),
    "random_walk": (RandomWalk, {"K": "u s-1/2"}),
    "line": (SpectralLine, {"sigma": "u", "f0": "Hz", "zeta": "1"}),
}


def model_components(model: NoiseModel) -> list[dict]:
    """Return a model as a list of ``{"kind": ..., parameter: value}`` records (the model JSON's ``components``)."""
    comps = model.components if isinstance(model, SumModel) else (model,)
    out = []
    for c in comps:
        kind = next((k for k, (cls, _) in _KINDS.items() if isinstance(c, cls)), None)
        if kind is None:
            raise TypeError(f"no record for a {type(c).__name__} component")
        out.append({"kind": kind, **{p: float(getattr(c, p)) for p in _KINDS[kind][1]}})
    return out


def model_from_components(records: list[dict]) -> NoiseModel:
    """Inverse of :func:`model_components`: one component as itself, several as a :class:`SumModel`."""
    comps = []
    for r in records:
        if r.get("kind") not in _KINDS:
            raise ValueError(f"unknown noise-model component {r.get('kind')!r}; known: {sorted(_KINDS)}")
        cls, params = _KINDS[r["kind"]]
        comps.append(cls(**{p: float(r[p]) for p in params}))
    if not comps:
        raise ValueError("a noise model needs at least one component")
    return comps[0] if len(comps) == 1 else SumModel(tuple(comps))


def without_null_parts(model: NoiseModel) -> NoiseModel:
    """Return the model less its components of no power (a FOGM of sigma 0, a walk of K 0, a white level 0).

    The same PSD; a filter designed with it carries no state that nothing drives. A model of no power at all is
    returned as it is.
    """
    comps = model_components(model)
    parts = [c for c in comps if any(v != 0.0 for k, v in c.items() if k in ("sigma", "K", "level"))]
    return model_from_components(parts or comps)


def scaled(model: NoiseModel, db: float) -> NoiseModel:
    """Return the model with its PSD raised by ``db`` decibels at every frequency (an inflated bound).

    Every component's power is multiplied by ``g = 10**(db/10)``: a FOGM's
    ``sigma`` and a random walk's ``K`` by ``sqrt(g)`` (``tau`` kept), white
    noise's ``level`` by ``g``. So ``scaled(m, db).sampled_psd(f, dt) == g *
    m.sampled_psd(f, dt)`` exactly in the limit of rounding, and the state
    space keeps its ``phi`` with ``Q``, ``R`` and ``P0`` scaled by ``g``.
    """
    g = 10.0 ** (float(db) / 10.0)
    comps = model.components if isinstance(model, SumModel) else (model,)
    out = []
    for c in comps:
        if isinstance(c, FOGM):
            out.append(FOGM(c.sigma * np.sqrt(g), c.tau))
        elif isinstance(c, WhiteNoise):
            out.append(WhiteNoise(c.level * g))
        elif isinstance(c, RandomWalk):
            out.append(RandomWalk(c.K * np.sqrt(g)))
        elif isinstance(c, Flicker):
            out.append(Flicker(c.sigma_f * np.sqrt(g)))
        elif isinstance(c, SpectralLine):
            out.append(SpectralLine(c.sigma * np.sqrt(g), c.f0, c.zeta))
        else:
            raise TypeError(f"cannot scale a {type(c).__name__} component")
    return SumModel(tuple(out)) if isinstance(model, SumModel) else out[0]
