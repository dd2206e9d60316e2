"""The IMU worked example (tropobound.noise.kalman.strapdown): predicted equals actual when the truth is the model,
exceeds it when the truth lies under the model, and falls short when it lies above (the check is not vacuous)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from tropobound.noise.kalman import strapdown_example
from tropobound.noise.models import FOGM, RandomWalk, SpectralLine, SumModel, WhiteNoise

DT = 0.01
MODELS = [
    SumModel((WhiteNoise(4e-6), FOGM(5e-4, 30.0), RandomWalk(2e-5))),
    SumModel((WhiteNoise(6e-8), RandomWalk(6.6e-5))),  # a kalibr pair
    SumModel((WhiteNoise(3e-5), FOGM(5e-3, 0.3), RandomWalk(1e-3), SpectralLine(0.02, 0.57, 0.12))),
]
F = np.geomspace(1e-9, 0.5 / DT, 60_000)


@pytest.mark.parametrize("model", MODELS, ids=["white+fogm+rw", "pair", "with a line"])
def test_eq4_with_the_model_as_truth_gives_the_filters_own_prediction(model):
    ex = strapdown_example(model, DT, fix_sd=np.sqrt(model.components[0].level))
    assert ex.actual_from_psd(F, model.sampled_psd(F, DT)) == pytest.approx(ex.predicted, rel=1e-5)


@pytest.mark.parametrize("model", MODELS, ids=["white+fogm+rw", "pair", "with a line"])
def test_a_truth_under_the_model_is_bounded_and_one_above_it_is_not(model):
    ex = strapdown_example(model, DT, fix_sd=np.sqrt(model.components[0].level))
    S = model.sampled_psd(F, DT)
    assert ex.actual_from_psd(F, 0.5 * S) < ex.predicted
    assert ex.actual_from_psd(F, 2.0 * S) > ex.predicted


def test_a_series_drawn_from_the_model_gives_the_prediction():
    """Monte Carlo: five records of 400,000 samples drawn from white + FOGM + walk, driven through the filter's
    error recursion; the mean sample variance is the prediction within 1 %."""
    model = MODELS[0]
    ex = strapdown_example(model, DT, fix_sd=2e-3)
    rng, n = np.random.default_rng(3), 400_000
    phi = np.exp(-DT / 30.0)
    got = []
    for _ in range(5):
        white = rng.normal(0, np.sqrt(4e-6 / DT), n)
        fogm = lfilter([1.0], [1.0, -phi], rng.normal(0, 5e-4 * np.sqrt(1 - phi**2), n))
        walk = np.cumsum(rng.normal(0, 2e-5 * np.sqrt(DT), n))
        got.append(ex.actual_from_series(white + fogm + walk))
    assert np.mean(got) == pytest.approx(ex.predicted, rel=0.01)
