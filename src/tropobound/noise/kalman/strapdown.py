"""The IMU worked example: one channel's error integrated by a strapdown filter, aided by a fix of the integral.

A gyro's error integrates into attitude, an accelerometer's into velocity: ``theta[k+1] = theta[k] + dt e[k]``
with ``e`` the sensor's error (u, the channel's units; ``theta`` in u s). The filter is designed with a noise
model of ``e`` (its states beside ``theta``, its white part the process noise of ``theta``) and aided every
sample by a fix ``z[k] = theta[k] + v[k]``. Its steady-state a posteriori variance of ``theta`` is the
predicted one; the actual one, when the true error has a given two-sided PSD, is Eq. 4's integral through the
error's transfer function, and for a recorded error the sample second moment of the error it drives: the check
of Eq. 4-5 on the quantity the filter's user reads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tropobound.noise.kalman.riccati import StateSpace, steady_state
from tropobound.noise.models import NoiseModel, without_null_parts

__all__ = ["StrapdownExample", "strapdown_example"]

#: A recorded error's drive starts at rest: the samples until the slowest mode falls to this are dropped.
TRANSIENT = 1e-3

#: The longest transient dropped, samples.
MAX_TAPS = 400_000


@dataclass(frozen=True)
class StrapdownExample:
    """A steady-state strapdown error filter designed with a noise model.

    Attributes
    ----------
    design : StateSpace
        States ``theta`` (u s) then the model's; ``z = theta + v``.
    gain : numpy.ndarray
        The steady-state Kalman gain (n x 1).
    predicted : float
        The filter's a posteriori variance of ``theta``, (u s)**2.
    dt : float
        Sample interval, s.
    """

    design: StateSpace
    gain: np.ndarray
    predicted: float
    dt: float

    @property
    def closed_loop(self) -> np.ndarray:
        """``A = (I - K H) F``: the a posteriori error's recursion."""
        return (np.eye(self.design.n) - self.gain @ self.design.H) @ self.design.F

    @property
    def error_input(self) -> np.ndarray:
        """``b = dt (I - K H) g``: how the sensor error enters the error (``g`` the unit vector of ``theta``).

        The truth is ``theta`` alone, ``s[k] = F s[k-1] + g dt e[k-1]``, so the a posteriori error
        ``eps = s - x`` obeys ``eps[k] = A eps[k-1] + b e[k-1] - K v[k]``: stable, with no integrator left.
        """
        g = np.zeros(self.design.n)
        g[0] = self.dt
        return (np.eye(self.design.n) - self.gain @ self.design.H) @ g

    def error_response(self, f: np.ndarray) -> np.ndarray:
        """Return ``theta``'s error per unit sensor error at ``f`` (Hz): ``c (zI - A)^-1 b``, z = exp(j 2 pi f dt)."""
        A, b, n = self.closed_loop, self.error_input, self.design.n
        z = np.exp(2j * np.pi * np.atleast_1d(np.asarray(f, dtype=float)) * self.dt)
        return np.array([np.linalg.solve(zi * np.eye(n) - A, b)[0] for zi in z])

    def fix_variance(self) -> float:
        """Return the actual variance's part from the fix's noise, (u s)**2: modelled exactly, common to both.

        ``R sum_k (c A^k K)**2`` in the modes of ``A``: with ``c A^k K = sum_i a_i lam_i^k``, the sum is
        ``sum_ij a_i a_j / (1 - lam_i lam_j)``, exact where a Lyapunov solve of slow modes is ill-conditioned.
        """
        lam, V = np.linalg.eig(self.closed_loop)
        a = V[0, :] * np.linalg.solve(V, self.gain[:, 0].astype(complex))
        total = np.sum(np.outer(a, a) / (1.0 - np.outer(lam, lam)))
        return float(self.design.R[0, 0] * total.real)

    def actual_from_psd(self, f: np.ndarray, psd: np.ndarray) -> float:
        """Return the actual variance of ``theta``'s error for a sensor error of two-sided PSD ``psd`` (u**2/Hz).

        On ``f`` (Hz, up to Nyquist): Eq. 4's integral, twice the trapezoid over ``f``, plus the fix's part.
        """
        H = self.error_response(f)
        return float(2.0 * np.trapezoid(np.abs(H) ** 2 * np.asarray(psd, dtype=float), f)) + self.fix_variance()

    def error_series(self, e: np.ndarray) -> np.ndarray:
        """Return ``theta``'s error driven by a recorded sensor error ``e`` (u), mode by mode (``lfilter``)."""
        from scipy.signal import lfilter

        lam, V = np.linalg.eig(self.closed_loop)
        w = np.linalg.solve(V, self.error_input.astype(complex))
        e = np.asarray(e, dtype=float)
        out = np.zeros(e.size)
        for i in range(lam.size):  # eps[k] = sum_i V[0, i] y_i[k], y_i[k] = lam_i y_i[k-1] + w_i e[k-1]
            y = lfilter([0.0, w[i]], [1.0, -lam[i]], e)
            out += (V[0, i] * y).real
        return out

    def settling(self) -> int:
        """Return the samples for the slowest mode of a transient from rest to fall to :data:`TRANSIENT`."""
        rho = float(np.max(np.abs(np.linalg.eigvals(self.closed_loop))))
        return int(min(np.ceil(np.log(TRANSIENT) / np.log(rho)), MAX_TAPS)) if 0 < rho < 1 else 1

    def actual_from_series(self, e: np.ndarray) -> float:
        """Return the sample variance of ``theta``'s error driven by a recorded sensor error ``e`` (u), plus the fix's.

        ``e``'s mean (the turn-on bias) is removed; the first :meth:`settling` samples, at most half the record,
        are the drive's transient from rest and are dropped.
        """
        e = np.asarray(e, dtype=float)
        err = self.error_series(e - e.mean())[min(self.settling(), e.size // 2) :]
        return float(np.mean(err**2)) + self.fix_variance()


def _design(model: NoiseModel, dt: float, fix_var: float) -> StateSpace:
    d = without_null_parts(model).state_space(dt)
    n = 1 + d.F.shape[0]
    F = np.eye(n)
    F[0, 1:] = dt * d.H[0]
    F[1:, 1:] = d.F
    Q = np.zeros((n, n))
    Q[0, 0] = dt**2 * d.R
    Q[1:, 1:] = d.Q
    H = np.zeros((1, n))
    H[0, 0] = 1.0
    return StateSpace(F, Q, H, np.array([[fix_var]]), ("theta", *d.states))


def strapdown_example(model: NoiseModel, dt: float, fix_sd: float) -> StrapdownExample:
    """Return the steady-state strapdown filter of one channel designed with ``model`` (u, u**2/Hz two-sided).

    ``fix_sd`` is the sd of the aiding fix of ``theta`` every sample (u s).
    """
    ss = _design(model, dt, fix_sd**2)
    K, P = steady_state(ss)
    return StrapdownExample(ss, K, float(P[0, 0]), dt)
