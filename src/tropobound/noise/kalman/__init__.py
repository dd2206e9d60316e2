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

Four concerns: :mod:`~tropobound.noise.kalman.riccati` (the design's predicted covariance, one Joseph
update, and a state-space truth's actual one), :mod:`~tropobound.noise.kalman.actual` (a truth given as a PSD
or a series), :mod:`~tropobound.noise.kalman.example` (the worked GNSS example) and
:mod:`~tropobound.noise.kalman.strapdown` (the IMU example: one channel's error integrated, aided).
"""

from tropobound.noise.kalman.actual import (
    driven_outer_sum,
    error_covariance_from_psd,
    error_covariance_from_series,
    error_covariances_from_series,
    error_moments_from_series,
)
from tropobound.noise.kalman.example import (
    GNSSExample,
    check_coordinates,
    error_impulse_response,
    gnss_example,
    mission_variances,
    tropo_covariance,
)
from tropobound.noise.kalman.riccati import (
    RATIO_TOLERANCE,
    StateSpace,
    bound_check,
    fogm_truth,
    joint_covariance,
    joseph_update,
    riccati,
    steady_state,
    truth_state_space,
)
from tropobound.noise.kalman.strapdown import StrapdownExample, strapdown_example

__all__ = [
    "RATIO_TOLERANCE",
    "GNSSExample",
    "StrapdownExample",
    "strapdown_example",
    "StateSpace",
    "bound_check",
    "check_coordinates",
    "driven_outer_sum",
    "error_covariance_from_psd",
    "error_covariance_from_series",
    "error_covariances_from_series",
    "error_impulse_response",
    "error_moments_from_series",
    "fogm_truth",
    "gnss_example",
    "joint_covariance",
    "joseph_update",
    "mission_variances",
    "riccati",
    "steady_state",
    "tropo_covariance",
    "truth_state_space",
]
