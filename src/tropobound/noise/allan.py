"""Allan variance of inertial sensor errors and its textbook links to the PSD models of Table 1.

Conventions (IEEE Std 952-1997, Annex C; El-Sheimy, Hou & Niu 2008): the
Allan variance of a rate (or specific force) process with two-sided PSD
``S(f)`` is

    sigma_A**2(T) = 4 int_0^inf S(f) sin(pi f T)**4 / (pi f T)**2 df,

and the noise terms read off an Allan deviation curve map to the PSD
components of :mod:`tropobound.models` as:

===================== ============== ===================================== =========================
term                   parameter      two-sided PSD                          Allan variance
===================== ============== ===================================== =========================
angle/velocity RW      N (u/sqrt(Hz)) ``N**2`` (``WhiteNoise(N**2)``)         ``N**2 / T``
bias instability       B (u)          ``B**2 / (2 pi f)`` (``Flicker(B)``)   ``2 ln2 / pi B**2`` (flat)
rate random walk       K (u sqrt(Hz)) ``(K / 2 pi f)**2`` (``RandomWalk(K)``) ``K**2 T / 3``
FOGM (sigma, tau)      u, s           Table 1                                :func:`avar_fogm`
===================== ============== ===================================== =========================

``u`` is rad/s for gyroscopes and m/s**2 for accelerometers. So N is read
where the -1/2 slope line crosses T = 1 s, K where the +1/2 line crosses
T = 3 s, and B is the flat minimum divided by ``sqrt(2 ln2 / pi) = 0.664``.
Table 1 writes the white level ``N0/2``, i.e. ``N0 = 2 N**2`` is the
one-sided level.

Datasheets quote N in deg/sqrt(h) (gyro) or m/s/sqrt(h) (accel) and B as
the Allan minimum in deg/h or mg; :func:`spec_model` converts.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy import integrate

from tropobound.noise.models import FOGM, Flicker, RandomWalk, SumModel, WhiteNoise
from tropobound.units import DEG, G0

__all__ = [
    "FLICKER_FLOOR",
    "octave_taus",
    "allan_deviation",
    "avar_white",
    "avar_flicker",
    "avar_random_walk",
    "avar_fogm",
    "model_avar",
    "avar_from_psd",
    "allan_parameters",
    "spec_model",
]

FLICKER_FLOOR = float(np.sqrt(2.0 * np.log(2.0) / np.pi))  # min ADEV / B = 0.664


def octave_taus(n: int, rate: float, min_clusters: int = 9) -> np.ndarray:
    """Averaging times ``2**k / rate`` (k >= 0) leaving at least ``min_clusters`` clusters of ``n`` samples, s."""
    k = np.arange(int(np.floor(np.log2(max(n / min_clusters, 1)))) + 1)
    return 2.0**k / rate


def allan_deviation(
    x: npt.ArrayLike, rate: float, taus: npt.ArrayLike | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Overlapping Allan deviation of a rate series (``allantools.oadev``, ``data_type="freq"``).

    Parameters
    ----------
    x : array_like
        Rate samples (u), uniformly spaced, no gaps.
    rate : float
        Sampling rate, Hz.
    taus : array_like, optional
        Averaging times, s (multiples of ``1/rate``); octave-spaced by default
        (:func:`octave_taus`).

    Returns
    -------
    taus, adev, adev_err, n_terms : numpy.ndarray
        Averaging times (s), Allan deviation (u), its 1-sigma error
        ``adev / sqrt(n_terms)`` and the number of terms.
    """
    import allantools

    x = np.asarray(x, dtype=float)
    if taus is None:
        taus = octave_taus(x.size, rate)
    t, adev, err, n = allantools.oadev(x, rate=rate, data_type="freq", taus=np.asarray(taus, dtype=float))
    return np.asarray(t), np.asarray(adev), np.asarray(err), np.asarray(n)


def avar_white(level: float, T: npt.ArrayLike) -> np.ndarray:
    """Allan variance of white noise of two-sided PSD ``level`` (``N**2``): ``level / T``."""
    return level / np.asarray(T, dtype=float)


def avar_flicker(B: float, T: npt.ArrayLike) -> np.ndarray:
    """Allan variance of flicker noise ``B**2/(2 pi f)``: the flat ``2 ln2 / pi B**2``."""
    return np.full(np.shape(T), 2.0 * np.log(2.0) / np.pi * B**2)


def avar_random_walk(K: float, T: npt.ArrayLike) -> np.ndarray:
    """Allan variance of a random walk ``(K / 2 pi f)**2``: ``K**2 T / 3``."""
    return K**2 * np.asarray(T, dtype=float) / 3.0


def avar_fogm(sigma: float, tau: float, T: npt.ArrayLike) -> np.ndarray:
    """Allan variance of a FOGM process (exponentially correlated noise), IEEE 952 Annex C.

    ``(2 sigma**2 tau / T) [1 - tau / (2 T) (3 - 4 exp(-T/tau) + exp(-2 T/tau))]``.
    """
    T = np.asarray(T, dtype=float)
    r = T / tau
    # small r: the bracket cancels to first order; its series keeps the digits
    big = 1.0 - (3.0 - 4.0 * np.exp(-r) + np.exp(-2.0 * r)) / (2.0 * np.maximum(r, 1e-300))
    small = r**2 / 3.0 - r**3 / 4.0 + 7.0 * r**4 / 60.0
    bracket = np.where(r < 1e-3, small, big)
    return 2.0 * sigma**2 * tau / T * bracket


def model_avar(model, T: npt.ArrayLike) -> np.ndarray:
    """Allan variance of a noise model (:class:`~tropobound.noise.models.NoiseModel`), u**2.

    The IEEE 952 closed form for each of Table 1's components (and sums of
    them); any other model with a ``psd`` goes through the integral,
    :func:`avar_from_psd`.
    """
    T = np.asarray(T, dtype=float)
    if isinstance(model, SumModel):
        return sum((model_avar(c, T) for c in model.components), np.zeros(T.shape))
    if isinstance(model, WhiteNoise):
        return avar_white(model.level, T)
    if isinstance(model, Flicker):
        return avar_flicker(model.sigma_f, T)
    if isinstance(model, RandomWalk):
        return avar_random_walk(model.K, T)
    if isinstance(model, FOGM):
        return avar_fogm(model.sigma, model.tau, T)
    if callable(getattr(model, "psd", None)):
        return avar_from_psd(model.psd, T)
    raise TypeError(f"no Allan variance for {type(model).__name__}: it has no psd(f)")


def avar_from_psd(psd, T: npt.ArrayLike, f_max: float = np.inf, x_split: float = 400.0, n: int = 40000) -> np.ndarray:
    """Allan variance from a two-sided PSD by the IEEE 952 integral (numerical quadrature).

    ``psd`` is a callable of frequency (Hz). In ``x = pi f T`` the integral is
    ``(4 / (pi T)) int S(x / (pi T)) sin(x)**4 / x**2 dx``; it is done by
    Simpson's rule in ``log x`` on ``[1e-8, x_split]`` with ``n`` points
    (resolving the oscillation), and beyond ``x_split`` with ``sin**4``
    replaced by its mean 3/8 (relative error about ``1/x_split**2``), so PSDs
    that diverge at f = 0 as fast as ``1/f**2`` are handled.
    """
    out = []
    for t in np.atleast_1d(np.asarray(T, dtype=float)):
        top = np.pi * f_max * t
        x1 = np.geomspace(1e-8, min(x_split, top), n)
        g1 = psd(x1 / (np.pi * t)) * np.sin(x1) ** 4 / x1 * 1.0  # integrand * x (d log x)
        total = integrate.simpson(g1, x=np.log(x1))
        if top > x_split:
            x2 = np.geomspace(x_split, min(top, 1e12), 4000)
            total += integrate.simpson(psd(x2 / (np.pi * t)) * 0.375 / x2, x=np.log(x2))
        out.append(4.0 / (np.pi * t) * total)
    return np.asarray(out)


def allan_parameters(T: npt.ArrayLike, adev: npt.ArrayLike) -> dict:
    """Textbook reading of an Allan deviation curve (IEEE 952): N, B, K and where B was read.

    N: the -1/2 slope line through the curve's lowest-T points, at T = 1 s
    (``N = adev(T) sqrt(T)`` minimised over the curve, i.e. the tangent
    line); K: the +1/2 line tangent from above, at T = 3 s
    (``K = min adev(T) sqrt(3 / T)``); B: the minimum over 0.664. Each is the
    tangent (smallest) line touching the curve, so a curve that is a sum of
    the three terms gives each parameter to within the other terms' share
    where it is read.
    """
    T = np.asarray(T, dtype=float)
    a = np.asarray(adev, dtype=float)
    k = int(np.argmin(a))
    return {
        "N": float(np.min(a * np.sqrt(T))),
        "K": float(np.min(a * np.sqrt(3.0 / T))),
        "B": float(a[k] / FLICKER_FLOOR),
        "B_tau_s": float(T[k]),
    }


def spec_model(kind: str, random_walk: float, bias_instability: float) -> SumModel:
    """Return a datasheet's noise figures as a PSD model: white (from ARW/VRW) plus flicker (from bias instability).

    Parameters
    ----------
    kind : {"gyro", "accel"}
    random_walk : float
        ARW in deg/sqrt(h) (gyro) or VRW in m/s/sqrt(h) (accel).
    bias_instability : float
        The Allan-deviation minimum in deg/h (gyro) or mg (accel) (the
        Sensonor and IEEE 952 practice).

    Returns
    -------
    SumModel
        ``WhiteNoise(N**2) + Flicker(B)`` in SI units (rad/s or m/s**2), two-sided.
    """
    if kind == "gyro":
        N = random_walk * DEG / 60.0  # deg/sqrt(h) -> rad/s/sqrt(Hz)
        B = bias_instability * DEG / 3600.0 / FLICKER_FLOOR
    elif kind == "accel":
        N = random_walk / 60.0  # m/s/sqrt(h) -> m/s**2/sqrt(Hz)
        B = bias_instability * 1e-3 * G0 / FLICKER_FLOOR
    else:
        raise ValueError(f"kind must be 'gyro' or 'accel', not {kind!r}")
    return SumModel((WhiteNoise(N**2), Flicker(B)))
