"""The filter's covariance analysis: predicted (Riccati, one Joseph update) and actual (a state-space truth).

With the bound check of Appendix B.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla

from tropobound.noise.models import NoiseModel

__all__ = [
    "StateSpace",
    "steady_state",
    "riccati",
    "joint_covariance",
    "bound_check",
    "fogm_truth",
    "truth_state_space",
]


@dataclass(frozen=True)
class StateSpace:
    """Discrete-time linear model ``x[k+1] = F x[k] + w``, ``z[k] = H x[k] + v``.

    Attributes
    ----------
    F, Q : numpy.ndarray
        State transition (n x n) and process-noise covariance (n x n).
    H, R : numpy.ndarray
        Measurement matrix (m x n) and measurement-noise covariance (m x m).
    names : tuple of str
        State names.
    P0 : numpy.ndarray
        Initial (a priori) covariance of the state.
    """

    F: np.ndarray
    Q: np.ndarray
    H: np.ndarray
    R: np.ndarray
    names: tuple = ()
    P0: np.ndarray | None = None

    @property
    def n(self) -> int:
        """The number of states."""
        return self.F.shape[0]


def joseph_update(Pm: np.ndarray, H: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return the Kalman gain and the a posteriori covariance (Joseph form) from the a priori ``Pm``.

    ``K = Pm H^T (H Pm H^T + R)^-1``, ``P = (I - K H) Pm (I - K H)^T + K R K^T``, symmetrised. Works on
    stacks of filters (leading axes broadcast), as :func:`~tropobound.noise.kalman.example.mission_variances`
    runs one per model.
    """
    Ht = np.swapaxes(H, -1, -2)
    K = np.swapaxes(np.linalg.solve(H @ Pm @ Ht + R, H @ Pm), -1, -2)
    A = np.eye(Pm.shape[-1]) - K @ H
    P = A @ Pm @ np.swapaxes(A, -1, -2) + K @ R @ np.swapaxes(K, -1, -2)
    return K, 0.5 * (P + np.swapaxes(P, -1, -2))


def steady_state(ss: StateSpace) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state gain and a posteriori covariance (``scipy.linalg.solve_discrete_are``).

    Returns
    -------
    K : numpy.ndarray
        Kalman gain (n x m).
    P : numpy.ndarray
        A posteriori error covariance predicted by the filter (n x n).
    """
    return joseph_update(sla.solve_discrete_are(ss.F.T, ss.H.T, ss.Q, ss.R), ss.H, ss.R)


def riccati(ss: StateSpace, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Time-varying gains and predicted a posteriori covariances from ``ss.P0``.

    Returns
    -------
    K : numpy.ndarray
        Gains, shape (n_steps, n, m).
    P : numpy.ndarray
        A posteriori covariances, shape (n_steps, n, n) (Joseph form).
    """
    n, m = ss.n, ss.H.shape[0]
    Pm = np.array(ss.P0, dtype=float)
    Ks = np.empty((n_steps, n, m))
    Ps = np.empty((n_steps, n, n))
    for k in range(n_steps):
        Ks[k], Ps[k] = joseph_update(Pm, ss.H, ss.R)
        Pm = ss.F @ Ps[k] @ ss.F.T + ss.Q
    return Ks, Ps


def joint_covariance(
    design: StateSpace,
    gains: np.ndarray,
    noise: StateSpace,
    index: int,
    R: np.ndarray | None = None,
) -> np.ndarray:
    """Actual error covariance when one modelled error state is replaced by a state-space truth.

    The truth is the design model with its state ``index`` (e.g. the
    tropospheric FOGM) replaced by ``u[k] = c s[k]``, ``s[k+1] = A s[k] + w``
    (``noise.F``, ``noise.Q``, ``c = noise.H`` as a row, stationary initial
    covariance ``noise.P0``); every other state and noise is as modelled.
    The filter ``xh[k] = xh-[k] + K_k (z[k] - H xh-[k])`` starts from
    ``xh-[0] = 0`` with the design's ``P0``. The error ``e = xh - x`` obeys

    ``e[k] = B_k F e[k-1] - B_k g (u[k] - phi u[k-1]) - B_k w_rest + K_k v[k]``,
    ``B_k = I - K_k H``,

    with ``g`` the unit vector of state ``index`` and ``phi = F[index,
    index]``; ``[e; s]`` is propagated exactly. Working in error coordinates
    keeps the analysis well conditioned when the modelled states themselves
    drift without bound (random walks, INS position). When the truth is the
    model itself the result equals the Riccati covariance.

    Parameters
    ----------
    design : StateSpace
        With ``P0``.
    gains : numpy.ndarray
        ``(n_steps, n, m)``: from :func:`riccati`, or a steady-state gain
        broadcast over the steps (``np.broadcast_to(K, (n_steps,) + K.shape)``).
    noise : StateSpace
        Truth of the replaced state (:func:`fogm_truth`).
    index : int
    R : numpy.ndarray, optional
        The true measurement noise, when it is not the design's: a design
        whose tropospheric model has a white part carries it in its ``R``,
        while in truth it is part of ``noise`` (pass ``GNSSExample.R_rest``).

    Returns
    -------
    numpy.ndarray
        Actual a posteriori error covariances, shape (n_steps, n, n), of the
        estimate against the true states, the replaced one being ``u``.
    """
    if gains.ndim != 3:
        raise ValueError("pass steady-state gains as a (n_steps, n, m) array, e.g. np.broadcast_to(K, ...)")
    F, H = design.F, design.H
    R = design.R if R is None else np.asarray(R, dtype=float)
    n = F.shape[0]
    g = np.zeros((n, 1))
    g[index] = 1.0
    Q_rest, P0_rest = (_without(np.array(m, dtype=float), index) for m in (design.Q, design.P0))
    out = np.empty((gains.shape[0], n, n))
    Py = None
    for k, K in enumerate(gains):
        B = np.eye(n) - K @ H
        if k == 0:
            Py = _joint_initial(B, K, g, noise, P0_rest, R)
        else:
            Py = _joint_step(Py, B, K, g, F, noise, Q_rest, R, phi=F[index, index])
        out[k] = 0.5 * (Py[:n, :n] + Py[:n, :n].T)
    return out


def _without(M: np.ndarray, index: int) -> np.ndarray:
    """``M`` with row and column ``index`` zeroed: the design's covariance of every state but the replaced one."""
    M[index, :] = M[:, index] = 0.0
    return M


def _joint_initial(B, K, g, noise: StateSpace, P0_rest, R) -> np.ndarray:
    """Covariance of ``[e0; s0]``: ``e0 = -B x0 + K v0`` with ``x0 = [rest; c s0]``."""
    c, S0 = noise.H.reshape(1, -1), noise.P0
    Gs = -B @ g @ c
    Pe = B @ P0_rest @ B.T + Gs @ S0 @ Gs.T + K @ R @ K.T
    Pes = Gs @ S0
    return np.block([[Pe, Pes], [Pes.T, S0]])


def _joint_step(Py, B, K, g, F, noise: StateSpace, Q_rest, R, *, phi: float) -> np.ndarray:
    """Covariance of ``[e; s]`` one step on (the recursion of :func:`joint_covariance`)."""
    An, Wn, c = noise.F, noise.Q, noise.H.reshape(1, -1)
    n, ns = F.shape[0], An.shape[0]
    Phi = np.block([[B @ F, -B @ g @ c @ (An - phi * np.eye(ns))], [np.zeros((ns, n)), An]])
    Gw = np.vstack([-B @ g @ c, np.eye(ns)])
    rest = np.block([[B @ Q_rest @ B.T + K @ R @ K.T, np.zeros((n, ns))], [np.zeros((ns, n + ns))]])
    return Phi @ Py @ Phi.T + Gw @ Wn @ Gw.T + rest


#: A Kalman check holds when actual <= predicted within this, relative (directions the tropospheric error does not
#: reach have actual = predicted = the exactly modelled part, equal only in floating point).
RATIO_TOLERANCE = 1e-9


def bound_check(P_actual: npt.ArrayLike, P_predicted: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Largest eigenvalue of ``P_actual - P_predicted`` per step, and the worst combination (App. B).

    Parameters
    ----------
    P_actual, P_predicted : array_like
        ``(..., n, n)``.

    Returns
    -------
    lam_max : numpy.ndarray
        Largest eigenvalue of the difference (the bound holds where <= 0).
    d_worst : numpy.ndarray
        Unit vector ``d`` attaining it (``d^T (P_act - P_pred) d = lam_max``).
    ratio_max : numpy.ndarray
        Largest ``d^T P_act d / d^T P_pred d`` over all ``d`` (generalised
        eigenvalue; <= 1 where the bound holds).
    """
    Pa = np.asarray(P_actual, dtype=float)
    Pp = np.asarray(P_predicted, dtype=float)
    w, v = np.linalg.eigh(Pa - Pp)
    lam = w[..., -1]
    d = v[..., :, -1]
    flat_a = Pa.reshape(-1, *Pa.shape[-2:])
    flat_p = np.broadcast_to(Pp, Pa.shape).reshape(-1, *Pa.shape[-2:])
    ratio = np.array([sla.eigh(a, p, eigvals_only=True)[-1] for a, p in zip(flat_a, flat_p)]).reshape(Pa.shape[:-2])
    return lam, d, ratio


def fogm_truth(components: list, dt: float, white_var: float = 0.0) -> StateSpace:
    """State-space truth of a scalar error: a sum of FOGMs and random walks, plus white noise.

    Parameters
    ----------
    components : list
        :class:`tropobound.models.FOGM` or :class:`tropobound.models.RandomWalk`.
    dt : float
        Sample interval, s.
    white_var : float
        Variance of an added white sequence, u**2 (a state with ``phi = 0``).

    Returns
    -------
    StateSpace
        ``H`` a row of ones (the error is the sum of the states), ``P0`` the
        stationary covariance (zero for random walks, which start at 0).
    """
    phis, qs, p0 = [], [], []
    for c in components:
        phi, q = c.discrete(dt)
        phis.append(phi)
        qs.append(q)
        p0.append(q / (1 - phi**2) if phi < 1 else 0.0)
    if white_var > 0:
        phis.append(0.0)
        qs.append(white_var)
        p0.append(white_var)
    k = len(phis)
    return StateSpace(np.diag(phis), np.diag(qs), np.ones((1, k)), np.zeros((1, 1)), P0=np.diag(p0))


def truth_state_space(model: NoiseModel, dt: float) -> StateSpace:
    """Return a noise model as a truth for :func:`joint_covariance`: its states, its white part one more state.

    The model's :meth:`~tropobound.noise.models.NoiseModel.state_space` at
    ``dt``, with the white variance ``R`` made a state of ``phi = 0`` so that
    the error is ``H s`` with no separate noise term.
    """
    d = model.state_space(dt)
    F, Q, P0, H = d.F, d.Q, d.P0, d.H
    if d.R > 0:
        F, Q, P0 = (sla.block_diag(M, [[v]]) for M, v in ((F, 0.0), (Q, d.R), (P0, d.R)))
        H = np.hstack([H, [[1.0]]])
    return StateSpace(np.atleast_2d(F), np.atleast_2d(Q), H.reshape(1, -1), np.zeros((1, 1)), P0=np.atleast_2d(P0))
