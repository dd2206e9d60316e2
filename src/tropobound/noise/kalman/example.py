"""The worked GNSS example and what it predicts.

Six satellites, receiver clock and the tropospheric bound as states; its error impulse response, its
tropospheric check and the variance a mission's filter predicts.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from tropobound.noise.kalman.riccati import StateSpace, joseph_update, steady_state, truth_state_space
from tropobound.noise.models import NoiseModel

__all__ = [
    "GNSSExample",
    "gnss_example",
    "error_impulse_response",
    "tropo_covariance",
    "check_coordinates",
    "mission_variances",
]


def _unit(el_deg: float, az_deg: float) -> np.ndarray:
    el, az = np.radians(el_deg), np.radians(az_deg)
    return np.array([np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el)])


@dataclass(frozen=True)
class GNSSExample:
    """The worked example: its design model and where the tropospheric residual enters."""

    design: StateSpace
    tropo_index: int
    mapping: np.ndarray  # how the zenith residual enters each measurement (m x 1)
    outputs: dict = field(default_factory=dict)  # output name -> unit vector d over the states
    white_var: float = 0.0  # the model's white part of the zenith residual, m**2 (in design.R as var m m^T)
    R_rest: np.ndarray | None = None  # the ranging noise alone (design.R without the tropospheric white part)
    # check coordinates (n_c x n) when the model has several tropospheric states (FOGM + random walk): the
    # other states kept, the tropospheric ones summed into one "zenith_tropo"; None: the states themselves
    check: np.ndarray | None = None
    tropo_states: tuple = ()

    @property
    def check_matrix(self) -> np.ndarray:
        """``check``, or the identity: the map from state errors to the errors the check compares."""
        return np.eye(self.design.n) if self.check is None else self.check

    @property
    def check_tropo_index(self) -> int:
        """Index of the zenith residual in check coordinates."""
        return self.tropo_index if self.check is None else self.check.shape[0] - 1


def _tropo_block(model: NoiseModel, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, tuple]:
    """Return the model's states as the filter's tropospheric block: ``phi``, ``q``, ``P0`` per state, white variance.

    A FOGM first (one stable state), optionally a random walk (``phi = 1``;
    its unknown start gets ``P0 = 1 m**2``); or a random walk alone (RTKLIB's tropospheric state).
    """
    d = model.state_space(dt)
    phi = np.diag(d.F) if d.n else np.zeros(0)
    ok = (
        d.n in (1, 2)
        and np.all(d.H == 1.0)
        and np.array_equal(d.F, np.diag(phi))
        and (phi[0] < 1.0 or d.states == ("random_walk",))
        and (d.n == 1 or d.states[1] == "random_walk")
    )
    if not ok:
        raise ValueError(
            "the example filters take a tropospheric model of a FOGM, optionally plus a random walk, or a random "
            f"walk alone, and white noise; got states {d.states}"
        )
    p0 = np.where(phi < 1.0, np.diag(d.P0), 1.0)
    return phi, np.diag(d.Q), p0, float(d.R), tuple(d.states)


def gnss_example(
    model: NoiseModel,
    dt: float,
    elevations_deg: tuple = (15.0, 25.0, 40.0, 55.0, 70.0, 85.0),
    azimuths_deg: tuple = (0.0, 200.0, 80.0, 290.0, 140.0, 30.0),
    sigma_range_m: float = 0.05,
    clock_q_m2_per_s: float = 1e-4,
    position_q_m2_per_s: float = 1e-6,
    ins: bool = False,
    accel_q_m2_per_s3: float = 1e-6,
) -> GNSSExample:
    """Return a static GNSS receiver (or an INS-aided one) estimating position, clock and zenith troposphere.

    Measurements ``z_i = -u_i . p + b + m(el_i) T + eps_i`` for satellites at
    the given elevations and azimuths, with ``m(el) = 1/sin(el)`` (the
    simplest mapping function), ``eps`` white with sd ``sigma_range_m``
    (carrier-smoothed ranges); the receiver clock ``b`` is a random walk; the
    position a slow random walk (``position_q_m2_per_s``: quasi-static, so a
    steady state exists); the
    zenith tropospheric residual ``T`` is the FOGM of ``model`` (state
    augmentation, ``phi``, ``q`` at ``dt``). A white part of ``model``
    (``bound.model: fogm_white``), of variance ``w`` per sample, is common to
    all satellites through the mapping, so it enters the measurement noise as
    ``w m m^T``. With
    ``ins=True`` it is instead driven by INS velocity states with white
    acceleration error (``accel_q_m2_per_s3``), a simple INS-aided variant.

    Returns
    -------
    GNSSExample
        ``outputs`` maps "east", "north", "up", "clock", "zenith_tropo" to
        their selection vectors.
    """
    u = np.array([_unit(e, a) for e, a in zip(elevations_deg, azimuths_deg)])
    mapf = 1.0 / np.sin(np.radians(np.asarray(elevations_deg)))
    m = u.shape[0]
    phi, q, p0, white, states = _tropo_block(model, dt)
    nt = phi.size
    tropo_names = ("zenith_tropo", "zenith_tropo_random_walk")[:nt]
    if ins:
        base = ("east", "north", "up", "v_east", "v_north", "v_up", "clock")
        F0 = np.eye(7)
        F0[0:3, 3:6] = dt * np.eye(3)
        Q0 = np.zeros((7, 7))
        qa = accel_q_m2_per_s3
        Q0[0:3, 0:3] = qa * dt**3 / 3 * np.eye(3)
        Q0[0:3, 3:6] = Q0[3:6, 0:3] = qa * dt**2 / 2 * np.eye(3)
        Q0[3:6, 3:6] = qa * dt * np.eye(3)
        Q0[6, 6] = clock_q_m2_per_s * dt
        H0 = np.hstack([-u, np.zeros((m, 3)), np.ones((m, 1))])
        p00 = [100.0] * 3 + [1.0] * 3 + [1e4]
    else:
        base = ("east", "north", "up", "clock")
        F0 = np.eye(4)
        Q0 = np.diag([position_q_m2_per_s * dt] * 3 + [clock_q_m2_per_s * dt])
        H0 = np.hstack([-u, np.ones((m, 1))])
        p00 = [100.0] * 3 + [1e4]
    names = base + tropo_names
    F = sla.block_diag(F0, np.diag(phi))
    Q = sla.block_diag(Q0, np.diag(q))
    H = np.hstack([H0, np.repeat(mapf[:, None], nt, axis=1)])
    P0 = np.diag(p00 + list(p0))
    R_rest = sigma_range_m**2 * np.eye(m)
    design = StateSpace(F, Q, H, R_rest + white * np.outer(mapf, mapf), names, P0)
    nb = len(base)
    tropo_states = tuple(range(nb, nb + nt))
    check = None
    if nt > 1 or phi[0] == 1.0:  # the sum of the tropospheric states against the residual; a walk has no Lyapunov truth
        check = np.zeros((nb + 1, nb + nt))
        check[:nb, :nb] = np.eye(nb)
        check[nb, nb:] = 1.0
    check_names = base + ("zenith_tropo",)
    eye = np.eye(len(check_names))
    outputs = {k: eye[check_names.index(k)] for k in ("east", "north", "up", "clock", "zenith_tropo")}
    return GNSSExample(design, nb, mapf[:, None], outputs, white, R_rest, check, tropo_states)


def error_impulse_response(ex: GNSSExample, K: np.ndarray, n_taps: int) -> np.ndarray:
    """Response of the steady-state filter's error to a unit impulse of the true zenith residual.

    With the true residual ``u`` in place of the FOGM state, the a
    posteriori error obeys ``e[k] = A e[k-1] - (I - K H) g (u[k] - phi u[k-1])``
    with ``A = (I - K H) F`` and ``g`` the unit vector of the tropospheric
    state. Returns ``h`` of shape (n_taps, n) so that ``e = h * u``.

    With several tropospheric states (``ex.check``: FOGM + random walk) the
    true split of ``u`` among them is not defined, so the response is of the
    errors in check coordinates: the estimate ``x[k] = A x[k-1] + K m u[k]``
    (``m`` the mapping) seen through ``C = ex.check``, less ``u`` on the
    summed tropospheric row: ``h[0] = C K m - g``, ``h[k] = C A^k K m``.
    For one state both forms agree (``A g = (I - K H) phi g``).
    """
    F, H = ex.design.F, ex.design.H
    n = F.shape[0]
    I = np.eye(n)
    A = (I - K @ H) @ F
    if ex.check is not None:
        C = ex.check
        x = (K @ ex.mapping)[:, 0]
        h = np.empty((n_taps, C.shape[0]))
        for k in range(n_taps):
            h[k] = C @ x
            x = A @ x
        h[0, ex.check_tropo_index] -= 1.0
        return h
    phi = F[ex.tropo_index, ex.tropo_index]
    b = -(I - K @ H)[:, ex.tropo_index]
    h = np.empty((n_taps, n))
    e = np.zeros(n)
    for k in range(n_taps):
        drive = (1.0 if k == 0 else 0.0) - (phi if k == 1 else 0.0)
        e = A @ e + b * drive
        h[k] = e
    return h


def tropo_covariance(ex: GNSSExample, K: np.ndarray, model: NoiseModel, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Split of the steady-state predicted covariance: the tropospheric part and the rest.

    The filter error (in the coordinates of :func:`check_coordinates`: the
    tropospheric state against the whole zenith residual ``u``) is a sum of
    independent contributions. The tropospheric one is the stationary
    covariance of ``e[k] = A e[k-1] - b (u[k] - phi u[k-1])`` (``A = (I - K
    H) F``, ``b = (I - K H) g``) for ``u`` the model's process, ``u = c s``
    with the states of :func:`truth_state_space`: a discrete Lyapunov
    equation for ``[e; s]``. The rest (clock, position, ranging noise
    ``R_rest``) is modelled exactly, so it is the same in prediction and in
    truth. For a FOGM the tropospheric part reduces to the Lyapunov solution
    for ``q b b^T``; :func:`check_coordinates` of the Riccati covariance equals
    the sum (a test checks it).

    Returns
    -------
    P_tropo, P_rest : numpy.ndarray
        (n x n), m**2 (and the states' units).
    """
    F, H, Q = ex.design.F, ex.design.H, ex.design.Q
    R_rest = ex.design.R if ex.R_rest is None else ex.R_rest
    n = F.shape[0]
    t = ex.tropo_index
    I = np.eye(n)
    A = (I - K @ H) @ F
    B = I - K @ H
    if ex.check is not None:
        # a random-walk part has no stationary truth for a Lyapunov equation: the tropospheric part is the
        # filter's own steady-state covariance (in check coordinates) less the exactly modelled rest
        Q_rest = Q.copy()
        for j in ex.tropo_states:
            Q_rest[j, :] = Q_rest[:, j] = 0.0
        C = ex.check
        P_r = C @ sla.solve_discrete_lyapunov(A, B @ Q_rest @ B.T + K @ R_rest @ K.T) @ C.T
        _, P = steady_state(ex.design)
        P_c = check_coordinates(ex, K, P)
        return 0.5 * (P_c - P_r + (P_c - P_r).T), 0.5 * (P_r + P_r.T)
    b = B[:, [t]]
    phi = F[t, t]
    truth = truth_state_space(model, dt)
    As, Ws, c = truth.F, truth.Q, truth.H
    ns = As.shape[0]
    M = np.block([[A, -b @ c @ (As - phi * np.eye(ns))], [np.zeros((ns, n)), As]])
    G = np.vstack([-b @ c, np.eye(ns)])
    Y = sla.solve_discrete_lyapunov(M, G @ Ws @ G.T)
    P_t = Y[:n, :n]
    Q_rest = Q.copy()
    Q_rest[t, t] = 0.0
    P_r = sla.solve_discrete_lyapunov(A, B @ Q_rest @ B.T + K @ R_rest @ K.T)
    return 0.5 * (P_t + P_t.T), 0.5 * (P_r + P_r.T)


def check_coordinates(ex: GNSSExample, K: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Return the filter's predicted covariance with the tropospheric state compared with the whole zenith residual.

    A design whose model has a white part ``w`` (variance per sample)
    estimates only the FOGM part ``T`` of the residual ``u = T + w``; the
    check compares its estimate with ``u``, whose error is ``e - g w``. Since
    the a posteriori error carries ``K m w`` of the same epoch,

    ``P_c = P - K m w g^T - g w m^T K^T + w g g^T``.

    For a FOGM model (``w = 0``) this is ``P`` itself.

    Parameters
    ----------
    P : numpy.ndarray
        ``(..., n, n)`` a posteriori covariances of the design, with gains
        ``K`` of shape ``(..., n, m)``.
    """
    w = ex.white_var
    C = ex.check_matrix
    P = np.asarray(P)
    if ex.check is not None:
        P = C @ P @ C.T
    if w == 0.0:
        return P
    g = np.zeros((C.shape[0], 1))
    g[ex.check_tropo_index] = 1.0
    Km = C @ np.asarray(K) @ ex.mapping  # (..., n_c, 1)
    cross = w * Km @ g.T
    return P - cross - np.swapaxes(cross, -1, -2) + w * (g @ g.T)


def mission_variances(models: Sequence[NoiseModel], dt: float, duration: float, sigma_range_m: float) -> np.ndarray:
    """Return the zenith tropospheric variance the worked example's filter predicts at the end of a mission, per model.

    Each model is the design of :func:`gnss_example` (six satellites,
    ranging noise ``sigma_range_m``, measurements every ``dt`` s), started
    from its prior (:attr:`StateSpace.P0`: the tropospheric state at its
    stationary variance) and run for ``duration`` s by the time-varying
    Riccati recursion (:func:`~tropobound.noise.kalman.riccati.joseph_update`, the update of
    :func:`~tropobound.noise.kalman.riccati.riccati`), all models at once as one stack. The variance is
    that of the estimate of the whole zenith residual (:func:`check_coordinates`:
    a white part included), m**2. This is what ``bound.tau_criterion:
    min_predicted_variance`` minimises over the frontier: the tightest bound
    for the user's filter rather than for sigma alone.
    """
    if not models:
        return np.zeros(0)
    examples = [gnss_example(m, dt, sigma_range_m=sigma_range_m) for m in models]
    shapes = {ex.design.F.shape for ex in examples}
    if len(shapes) != 1:
        raise ValueError("mission_variances takes models of one kind (the same tropospheric states)")
    F = np.stack([ex.design.F for ex in examples])
    Q = np.stack([ex.design.Q for ex in examples])
    H = np.stack([ex.design.H for ex in examples])
    R = np.stack([ex.design.R for ex in examples])
    Pm = np.stack([np.asarray(ex.design.P0, float) for ex in examples])
    for _ in range(max(1, int(np.ceil(duration / dt)))):
        K, P = joseph_update(Pm, H, R)
        Pm = F @ P @ np.swapaxes(F, -1, -2) + Q
    out = np.empty(len(models))
    for i, ex in enumerate(examples):
        Pc = check_coordinates(ex, K[i], P[i])
        out[i] = Pc[ex.check_tropo_index, ex.check_tropo_index]
    return out
