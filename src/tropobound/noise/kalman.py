"""Kalman-filter covariance analysis: the guarantee of PSD bounding, checked (paper Eq. 4-5, 10, 23, App. B).

A filter is *designed* with a model (the fitted FOGM bound augmented as a
state); its Riccati recursion gives the *predicted* error covariance. The
*actual* error covariance is computed for a true input that differs from the
model: a state-space truth (FOGMs, sums of them, white noise, random walk)
by joint propagation of the truth states and the filter estimate; a truth
given only as a PSD through the filter's error transfer function (Eq. 4,
10, 23); a truth given as a measured series by driving the filter's error
dynamics with it. The bound holds when ``P_actual <= P_predicted`` in the
positive semi-definite sense, i.e. for every linear combination of the
states (Appendix B); :func:`bound_check` reports the largest eigenvalue of
``P_actual - P_predicted`` and the worst combination.

Conventions: discrete time at the sample interval ``dt``; PSDs two-sided on
``[-1/(2 dt), 1/(2 dt)]`` (the variance of a sequence is the integral of its
PSD over that band); a posteriori (after-update) covariances.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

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
    "check_coordinates",
    "GNSSExample",
    "gnss_example",
    "error_impulse_response",
    "error_covariance_from_psd",
    "error_covariance_from_series",
    "error_covariances_from_series",
    "error_moments_from_series",
    "driven_outer_sum",
    "tropo_covariance",
    "mission_variances",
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


def steady_state(ss: StateSpace) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state gain and a posteriori covariance (``scipy.linalg.solve_discrete_are``).

    Returns
    -------
    K : numpy.ndarray
        Kalman gain (n x m).
    P : numpy.ndarray
        A posteriori error covariance predicted by the filter (n x n).
    """
    Pm = sla.solve_discrete_are(ss.F.T, ss.H.T, ss.Q, ss.R)
    S = ss.H @ Pm @ ss.H.T + ss.R
    K = np.linalg.solve(S, ss.H @ Pm).T
    I = np.eye(ss.n)
    P = (I - K @ ss.H) @ Pm @ (I - K @ ss.H).T + K @ ss.R @ K.T
    return K, 0.5 * (P + P.T)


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
    I = np.eye(n)
    Ks = np.empty((n_steps, n, m))
    Ps = np.empty((n_steps, n, n))
    for k in range(n_steps):
        S = ss.H @ Pm @ ss.H.T + ss.R
        K = np.linalg.solve(S, ss.H @ Pm).T
        P = (I - K @ ss.H) @ Pm @ (I - K @ ss.H).T + K @ ss.R @ K.T
        Ks[k], Ps[k] = K, 0.5 * (P + P.T)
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
    its unknown start gets ``P0 = 1 m**2``).
    """
    d = model.state_space(dt)
    phi = np.diag(d.F) if d.n else np.zeros(0)
    ok = (
        d.n in (1, 2)
        and np.all(d.H == 1.0)
        and np.array_equal(d.F, np.diag(phi))
        and phi[0] < 1.0
        and (d.n == 1 or d.states[1] == "random_walk")
    )
    if not ok:
        raise ValueError(
            "the example filters take a tropospheric model of a FOGM, optionally plus a random walk and white "
            f"noise; got states {d.states}"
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
    if nt > 1:  # the check compares the sum of the tropospheric states with the residual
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


def error_covariance_from_psd(h: np.ndarray, f: np.ndarray, psd: np.ndarray, dt: float) -> np.ndarray:
    """Error covariance for a true input of two-sided PSD ``psd`` (Eq. 4, 23): ``int H S H^H df``.

    ``H(f) = sum_k h[k] exp(-j 2 pi f k dt)``; the integral over
    ``[-f_N, f_N]`` is twice the trapezoid over ``[0, f_N]`` of the real part.
    """
    k = np.arange(h.shape[0])
    Hf = np.exp(-2j * np.pi * np.outer(f, k) * dt) @ h  # (F, n)
    integrand = np.einsum("fi,fj->fij", Hf, Hf.conj()).real * psd[:, None, None]
    return 2.0 * np.trapezoid(integrand, f, axis=0)


def _lag_gram(h: np.ndarray) -> np.ndarray:
    """``G[d] = sum_l h[l] h[l+d]^T + (its transpose for d > 0)``, ``d = 0..L-1``, by FFT: ``(L, n, n)``."""
    from scipy import fft as sfft

    L = h.shape[0]
    nf = sfft.next_fast_len(2 * L, real=True)
    Hf = sfft.rfft(h, nf, axis=0)  # (F, n)
    C = sfft.irfft(np.einsum("fi,fj->fij", Hf.conj(), Hf), nf, axis=0)[:L]  # C[d, i, j] = sum_l h[l, i] h[l+d, j]
    G = C + np.swapaxes(C, 1, 2)
    G[0] = C[0]
    return G


@lru_cache(maxsize=8)
def _filter_gram(shape: tuple[int, int], data: bytes) -> np.ndarray:
    """:func:`_lag_gram` of the filter ``h`` given by its bytes, once per filter: every segment drives the same one."""
    G = _lag_gram(np.frombuffer(data).reshape(shape))
    G.flags.writeable = False
    return G


def driven_outer_sum(
    h: np.ndarray, u: np.ndarray, G: np.ndarray | None = None, T: np.ndarray | None = None
) -> np.ndarray:
    """``sum_{k=L}^{N-1} e[k] e[k]^T`` for the FIR output ``e[k] = sum_{l<L} h[l] u[k-l]``, without forming ``e``.

    The sum over the whole zero-padded convolution is ``sum_d T[d] G[d]``,
    with ``T[d] = sum_j u[j] u[j+d]`` the lagged products of ``u``
    (:func:`tropobound.spectral.acf.lagged_products`) and ``G`` the lag Gram
    matrices of ``h`` (:func:`_lag_gram`); from it are taken the ``L``
    outputs of the transient and the ``L - 1`` past the end, which need only
    the first and last ``L`` samples. Exact to rounding, at the cost of one
    ``N log L`` transform and ``O(L n**2)``, instead of ``n`` convolutions of
    length ``N``.

    Parameters
    ----------
    h : numpy.ndarray
        Impulse response, ``(L, n)``.
    u : numpy.ndarray
        Input without gaps, ``N > 2 L`` samples, units u.
    G : numpy.ndarray, optional
        :func:`_lag_gram` of ``h`` (computed when absent).
    T : numpy.ndarray, optional
        Lagged products of ``u`` to at least lag ``L - 1`` (computed when
        absent): several filters driven by one series share them.

    Returns
    -------
    numpy.ndarray
        ``(n, n)``, units u**2 times those of ``h`` squared.
    """
    from tropobound.spectral.acf import convolve, lagged_products

    u = np.asarray(u, dtype=float)
    L, N = h.shape[0], u.size
    if N <= 2 * L:
        raise ValueError(f"need more than 2 L = {2 * L} samples, got {N}")
    G = _lag_gram(h) if G is None else G
    T = lagged_products(u, max_lag=L - 1) if T is None else T[:L]
    head = convolve(u[:L, None], h)[:L]  # outputs 0..L-1 (the transient)
    tail = convolve(u[N - L :, None], h)[L:]  # outputs N..N+L-2 (past the end)
    return np.tensordot(T, G, axes=1) - head.T @ head - tail.T @ tail


def error_covariance_from_series(h: np.ndarray, u: np.ndarray, max_gap: int = 12) -> tuple[np.ndarray, int]:
    """Sample covariance of the error when the filter is driven by a measured residual series.

    Gaps of at most ``max_gap`` epochs are bridged linearly (a filter would
    coast through them); longer gaps split the series into runs. The first
    ``len(h)`` outputs of each run (the transient) are dropped. The error
    ``e[k] = sum_l h[l] u[k-l]`` itself is never formed: its sum of outer
    products is :func:`driven_outer_sum`. One filter of
    :func:`error_covariances_from_series`.

    Returns
    -------
    P : numpy.ndarray
        Sample covariance (n x n) of the error, about zero (the error of an
        unbiased filter on a zero-mean input).
    n_used : int
        Samples it is based on.

    Raises
    ------
    ValueError
        When no run is longer than twice the filter.
    """
    out = error_covariances_from_series((h,), u, max_gap)[0]
    if out is None:
        raise ValueError("no run of the series is long enough for the filter's transient")
    return out


def error_covariances_from_series(
    hs: tuple[np.ndarray, ...], u: np.ndarray, max_gap: int = 12, remove_mean: bool = True
) -> list[tuple[np.ndarray, int] | None]:
    """:func:`error_covariance_from_series` of several filters driven by one series.

    The runs, their bridging and their lagged products (to the longest
    filter) are computed once for all filters. A filter for which no run is
    longer than twice its length gets None. With ``remove_mean`` False the
    series drives the filters with its mean kept, and the result is the
    error's sample second moment (a bias's response included). Both come
    from one pass: :func:`error_moments_from_series`.
    """
    moments = error_moments_from_series(hs, u, max_gap)
    return [None if r is None else (r[0] if remove_mean else r[1], r[2]) for r in moments]


def error_moments_from_series(
    hs: tuple[np.ndarray, ...], u: np.ndarray, max_gap: int = 12
) -> list[tuple[np.ndarray, np.ndarray, int] | None]:
    """Return the error's sample covariance (mean removed) and second moment (mean kept) of several filters.

    The filters are driven by one series, in one pass.

    With ``y`` the series less its mean ``m``, each filter's error over the
    summed outputs ``k = L .. N-1`` of a run is ``e[k] + m s`` (``s = sum_l
    h[l]``, the filter's DC gain as truncated), so the kept moment is
    ``sum e e^T + m (E s^T + s E^T) + (N - L) m**2 s s^T`` with ``E = sum_k
    e[k] = sum_l h[l] sum_{j=L-l}^{N-1-l} y[j]``: window sums of ``y`` from
    its prefix sums. The mean-removed sum is :func:`driven_outer_sum`.

    Returns
    -------
    list of (P_removed, P_kept, n_used) or None
        Per filter: (n x n) in the input's units squared, and the samples used;
        None when no run is longer than twice the filter.
    """
    from tropobound.spectral.acf import lagged_products

    x = np.asarray(u, dtype=float)
    m = float(np.nanmean(x))
    x = x - m
    idx = np.flatnonzero(np.isfinite(x))
    cut = np.flatnonzero(np.diff(idx) > max_gap + 1)
    starts = np.concatenate([[idx[0]], idx[cut + 1]])
    stops = np.concatenate([idx[cut] + 1, [idx[-1] + 1]])
    grams = [_filter_gram(h.shape, np.ascontiguousarray(h, dtype=float).tobytes()) for h in hs]
    acc = [np.zeros((h.shape[1], h.shape[1])) for h in hs]
    kept = [np.zeros((h.shape[1], h.shape[1])) for h in hs]
    n_used = [0] * len(hs)
    for a, b in zip(starts, stops):
        usable = [k for k, h in enumerate(hs) if b - a > 2 * h.shape[0]]
        if not usable:
            continue
        seg = x[a:b]
        ok = np.isfinite(seg)
        seg = np.interp(np.arange(seg.size), np.flatnonzero(ok), seg[ok])
        T = lagged_products(seg, max_lag=max(hs[k].shape[0] for k in usable) - 1)
        c = np.concatenate([[0.0], np.cumsum(seg)])
        N = seg.size
        for k in usable:
            h = hs[k]
            L = h.shape[0]
            P = driven_outer_sum(h, seg, grams[k], T)
            lags = np.arange(L)
            E = h.T @ (c[N - lags] - c[L - lags])
            s = h.sum(axis=0)
            acc[k] += P
            kept[k] += P + m * (np.outer(E, s) + np.outer(s, E)) + (N - L) * m**2 * np.outer(s, s)
            n_used[k] += N - L
    return [(P / n, K / n, n) if n else None for P, K, n in zip(acc, kept, n_used)]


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
    Riccati recursion of :func:`riccati`, all models at once. The variance is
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
    Ht = np.swapaxes(H, -1, -2)
    eye = np.eye(F.shape[-1])
    for _ in range(max(1, int(np.ceil(duration / dt)))):
        S = H @ Pm @ Ht + R
        K = np.swapaxes(np.linalg.solve(S, H @ Pm), -1, -2)
        A = eye - K @ H
        P = A @ Pm @ np.swapaxes(A, -1, -2) + K @ R @ np.swapaxes(K, -1, -2)
        Pm = F @ P @ np.swapaxes(F, -1, -2) + Q
    out = np.empty(len(models))
    for i, ex in enumerate(examples):
        Pc = check_coordinates(ex, K[i], 0.5 * (P[i] + P[i].T))
        out[i] = Pc[ex.check_tropo_index, ex.check_tropo_index]
    return out
