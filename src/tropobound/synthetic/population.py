"""Populations of stations with known truth, for measuring coverage: fit on one draw, check on another.

A *population* is a distribution of stations: each station's FOGM sigma,
tau, white noise, seasonal modulation, gaps (and, for a few, a random walk
that makes them unstable, 1/f^2) are drawn independently from the same
ranges. Two draws of one population (two seeds) are therefore exchangeable
stations, which is what ``bound.coverage`` speaks of: fit a bound on the
first draw, count how many stations of the second lie under it.

The truth of a stationary station is its generating FOGM + white ACF at its
largest seasonal sigma, seen through the Langel window: what the Eq. 13
estimate of its noisiest stretch estimates (:func:`windowed_truth`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from tropobound.noise.models import FOGM
from tropobound.spectral.psd import max_lag_samples, psd_from_acf
from tropobound.synthetic.fleet import StationTruth, generate_fleet, sigma_profile

__all__ = ["Population", "draw_population", "draw_stations", "windowed_truth", "held_out_scores", "against_truth"]


@dataclass(frozen=True)
class Population:
    """The ranges stations are drawn from (:func:`~tropobound.synthetic.fleet.generate_fleet`'s keywords).

    Attributes
    ----------
    sigma_range_m, tau_range_s, white_range_m : tuple of float
        FOGM sd (m, uniform), correlation time (s, log-uniform), white sd (m, uniform).
    seasonal_fraction : float
        Share of stations whose sigma varies over the year (slowly varying ACF, Eq. 3).
    gap_fraction_range : tuple of float
        Random missing epochs per station.
    unstable_fraction : float
        Share of stations given a random walk (an unstable, 1/f^2 error).
    walk_m_per_sqrt_s : float
        The walk's K, m/s**0.5.
    """

    sigma_range_m: tuple[float, float] = (0.02, 0.06)
    tau_range_s: tuple[float, float] = (1800.0, 4 * 3600.0)
    white_range_m: tuple[float, float] = (0.0, 0.005)
    seasonal_fraction: float = 0.3
    gap_fraction_range: tuple[float, float] = (0.0, 0.05)
    unstable_fraction: float = 0.0
    walk_m_per_sqrt_s: float = 3e-5


def draw_population(rng: np.random.Generator, unstable_fraction: float = 0.05) -> Population:
    """Return a random population: its sigma, tau and white ranges, seasonal share and gaps drawn from broad ranges."""
    s0 = float(rng.uniform(0.01, 0.05))
    t0 = float(np.exp(rng.uniform(np.log(900.0), np.log(3 * 3600.0))))
    w1 = float(rng.choice([0.0, rng.uniform(0.002, 0.01)]))
    return Population(
        sigma_range_m=(s0, s0 * float(rng.uniform(1.2, 3.0))),
        tau_range_s=(t0, t0 * float(rng.uniform(1.5, 4.0))),
        white_range_m=(0.0, w1),
        seasonal_fraction=float(rng.uniform(0.0, 0.5)),
        gap_fraction_range=(0.0, float(rng.uniform(0.0, 0.1))),
        unstable_fraction=float(unstable_fraction),
    )


def draw_stations(
    population: Population, n_stations: int, *, seed: int, days: float, sample_interval_s: float
) -> tuple[xr.Dataset, list[StationTruth], np.ndarray]:
    """One draw of ``n_stations`` from the population.

    Returns
    -------
    dataset : xarray.Dataset
        As :func:`~tropobound.synthetic.fleet.generate_fleet` (no storm, no outage).
    truth : list of StationTruth
    unstable : numpy.ndarray
        Per station, whether a random walk was added (its truth is not stationary).
    """
    ds, truth = generate_fleet(
        seed=seed,
        n_stations=n_stations,
        days=days,
        sample_interval_s=sample_interval_s,
        sigma_range_m=population.sigma_range_m,
        tau_range_s=population.tau_range_s,
        white_range_m=population.white_range_m,
        seasonal_fraction=population.seasonal_fraction,
        gap_fraction_range=population.gap_fraction_range,
        outage_fraction=0.0,
        storm_station=None,
    )
    rng = np.random.default_rng([seed, 1])
    unstable = rng.random(n_stations) < population.unstable_fraction
    if unstable.any():
        x = ds["residual"].values
        k = population.walk_m_per_sqrt_s * np.sqrt(sample_interval_s)
        steps = k * rng.standard_normal((int(unstable.sum()), x.shape[1]))
        x[unstable] += np.cumsum(steps, axis=1)
    return ds, truth, unstable


def windowed_truth(
    truth: StationTruth, dt: float, T1: float, T2: float, days: float | None = None, pad_factor: int = 4
) -> np.ndarray:
    """Return the station's true PSD through the Langel window (Eq. 11-13 of its true ACF), two-sided, m2/Hz.

    The FOGM at its largest seasonal sigma over the record's first ``days``
    (the whole year when None; :func:`~tropobound.synthetic.fleet.sigma_profile`)
    plus the white noise: the mean of the Eq. 13 estimate of its noisiest
    stretch, on the grid of :func:`~tropobound.spectral.psd.psd_from_acf`.
    """
    sigma = truth.sigma_max_m
    if days is not None:
        doy = 1.0 + np.arange(0.0, float(days), 0.01)
        sigma = float(sigma_profile(doy, truth.sigma_m, truth.seasonal_amplitude, truth.seasonal_peak_doy, 365.0).max())
    lags = np.arange(max_lag_samples(T2, dt) + 1) * dt
    R = FOGM(sigma, truth.tau_s).acf(lags)
    R[0] += truth.white_sigma_m**2
    return psd_from_acf(R, dt, T1, T2, pad_factor)


def held_out_scores(model, dataset: xr.Dataset, config: dict, threads: int = 1) -> np.ndarray:
    """Per station of ``dataset``, by how much (dB) the envelope of its segments exceeds ``model`` (<= 0: under it).

    The stations go through the same validation, segmentation and Eq. 13
    estimates as a fit (:func:`tropobound.fit_bound`, with ``config``), and
    each station's envelope (what the fit takes, on the bound's constraints)
    is compared with ``model.sampled_psd``: the score of
    :mod:`tropobound.stages.coverage`, for stations the fit never saw.
    """
    from tropobound.api import fleet_spectra, residual_dataset
    from tropobound.config import settings
    from tropobound.config_types import section
    from tropobound.noise.bound import margins_db
    from tropobound.stages.coverage import held_out_envelopes

    ds, spectra = fleet_spectra(residual_dataset(dataset), section("", settings(config)), threads=threads)
    h = held_out_envelopes(spectra, ds["time"].values[0])
    env = h["held_out_envelope"].values.max(axis=1)
    bound = model.sampled_psd(h["constraint_frequency"].values, float(ds.attrs["sample_interval_s"]))
    return -margins_db(np.broadcast_to(bound, env.shape), env).min(axis=1)


def against_truth(
    bound,
    truth: list[StationTruth],
    unstable: np.ndarray,
    new_truth: list[StationTruth],
    new_unstable: np.ndarray,
    *,
    dt: float,
    T1: float,
    T2: float,
    days: float,
) -> tuple[float, np.ndarray]:
    """How tight and how safe a fitted bound is against the known truth of its population.

    Parameters
    ----------
    bound : tropobound.api.FleetBound
        A bound fitted on a draw whose truth is ``truth`` (``unstable`` marks the stations given a random walk).
    new_truth, new_unstable : list of StationTruth, numpy.ndarray
        A second draw of the same population, which the fit never saw.
    dt, T1, T2, days : float
        Sample interval, window (s) and record length (days) of both draws.

    Returns
    -------
    sigma_ratio : float
        The bound's sigma over that of the tightest FOGM whose sampled PSD covers every true windowed PSD
        (:func:`windowed_truth`) of the fitted draw's stable stations (``fit_fogm`` on their maximum, tau from 600 s
        to 1e6 s): 1 is as tight as the truth allows.
    truth_excess_db : numpy.ndarray
        Per stable station of the new draw, by how much its true windowed PSD exceeds the bound's sampled PSD at
        its worst frequency, dB (<= 0: the bound covers it).
    """
    from tropobound.noise.bound import fit_fogm, margins_db

    f = bound.envelope["frequency"].values
    true_env = np.max([windowed_truth(t, dt, T1, T2, days) for t, u in zip(truth, unstable) if not u], axis=0)
    reference = fit_fogm(true_env, f, dt, tau_grid=np.geomspace(600.0, 1e6, 200)).sigma
    new_true = np.stack([windowed_truth(t, dt, T1, T2, days) for t, u in zip(new_truth, new_unstable) if not u])
    offered = np.broadcast_to(bound.model.sampled_psd(f, dt), new_true.shape)
    return float(bound.fit.sigma / reference), -margins_db(offered, new_true).min(axis=1)
