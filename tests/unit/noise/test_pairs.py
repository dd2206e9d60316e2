"""White + random-walk pairs that bound a model (tropobound.noise.pairs): on or above it everywhere, tight, and
drawn as kalibr draws them they have the PSD they state."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import welch

from tropobound.noise.models import FOGM, RandomWalk, SpectralLine, SumModel, WhiteNoise
from tropobound.noise.pairs import (
    Pair,
    dense_grid,
    dominance,
    line_peak,
    pair_frontier,
    random_walk_only,
    tightest_pair,
)

DT = 0.01
MODELS = {
    "fogm": FOGM(5e-3, 2.0),
    "white+fogm+rw": SumModel((WhiteNoise(3e-7), FOGM(4e-4, 40.0), RandomWalk(2e-5))),
    "with a line": SumModel((WhiteNoise(3e-5), FOGM(5e-3, 0.3), RandomWalk(1e-3), SpectralLine(0.02, 0.57, 0.12))),
    "a narrow line": SumModel((WhiteNoise(6e-8), RandomWalk(6e-6), SpectralLine(1e-3, 17.9, 0.004))),
}


def _lines(model) -> list[float]:
    return [c.f0 for c in getattr(model, "components", ()) if isinstance(c, SpectralLine)]


def _worst_ratio(pair: Pair, model, f_low: float) -> float:
    """The pair's least PSD ratio to the model on a grid 25 times denser than the constraints', reaching far below."""
    f = np.geomspace(f_low * 1e-4, 0.5 / DT, 400_000)
    f = np.concatenate([f, [line_peak(c, DT) for c in getattr(model, "components", ()) if isinstance(c, SpectralLine)]])
    return float(np.min(pair.model.sampled_psd(f, DT) / model.sampled_psd(f, DT)))


@pytest.mark.parametrize("name", list(MODELS))
def test_the_tightest_pair_lies_on_or_above_the_model_everywhere_and_touches_it(name):
    model, f_low = MODELS[name], 1e-4
    dom = dominance(model, dense_grid(f_low, DT, _lines(model)), DT)
    pair = tightest_pair([dom], 10.0, 1000 / 3)
    assert dom.holds(pair)
    worst = _worst_ratio(pair, model, f_low)
    assert 1.0 <= worst < 1.01, worst  # a bound, and a tight one: it touches the model somewhere
    if isinstance(model, SumModel):
        walk = next(c for c in model.components if isinstance(c, RandomWalk))
        assert pair.random_walk >= walk.K  # below the lowest frequency, only a walk can follow a walk


def test_one_pair_bounds_every_channel_of_a_kind():
    """Stacked constraints: the kind's pair bounds each channel, and costs at least what each alone would."""
    models = [MODELS["white+fogm+rw"], MODELS["with a line"]]
    doms = [dominance(m, dense_grid(1e-4, DT, _lines(m)), DT) for m in models]
    pair = tightest_pair(doms, 10.0, 1000 / 3)
    for m, d in zip(models, doms):
        assert d.holds(pair) and _worst_ratio(pair, m, 1e-4) >= 1.0
        alone = tightest_pair([d], 10.0, 1000 / 3)
        assert (
            pair.density**2 * 10 + pair.random_walk**2 * 1000 / 3
            >= alone.density**2 * 10 + alone.random_walk**2 * 1000 / 3
        )


def test_a_random_walk_dominates_a_fogm_at_about_2_sigma2_over_tau():
    """Continuous time: q = 2 sigma^2 / tau is the least walk above a FOGM at every frequency; sampled at dt << tau
    the least walk is within a percent of it, and bounds the sampled FOGM everywhere."""
    sigma, tau, dt = 0.09, 13.9 * 3600.0, 300.0
    fogm = FOGM(sigma, tau)
    dom = dominance(fogm, dense_grid(1 / (30 * 86400.0), dt), dt)
    pair = random_walk_only([dom])
    assert pair.density == 0.0 and pair.random_walk == pytest.approx(np.sqrt(2 * sigma**2 / tau), rel=0.01)
    f = np.geomspace(1e-12, 0.5 / dt, 200_000)
    assert np.all(RandomWalk(pair.random_walk).sampled_psd(f, dt) >= fogm.sampled_psd(f, dt))
    assert np.min(RandomWalk(pair.random_walk * 0.99).sampled_psd(f, dt) / fogm.sampled_psd(f, dt)) < 1  # the least


def test_the_frontier_runs_from_the_least_walk_to_the_walk_alone_and_every_pair_bounds():
    model = MODELS["white+fogm+rw"]
    dom = dominance(model, dense_grid(1e-4, DT), DT)
    front = pair_frontier([dom], 21)
    assert front["random_walk"].is_monotonic_increasing and front["density"].is_monotonic_decreasing
    assert front["density"].iloc[-1] == 0.0
    for n, k in zip(front["density"], front["random_walk"]):
        assert dom.holds(Pair(float(n), float(k)))


@pytest.mark.parametrize("pair", [Pair(2.5e-3, 0.0), Pair(2.5e-3, 4e-4), Pair(0.0, 1e-3)])
def test_noise_drawn_as_kalibr_discretises_the_pair_has_the_stated_psd(pair):
    """kalibr's convention at the recording's rate: white samples of sd n / sqrt(dt), walk increments of sd
    K sqrt(dt). Their Welch PSD (two-sided) matches n^2 + K^2 dt^2 / (4 sin^2(pi f dt)) within its sampling error."""
    rng = np.random.default_rng(7)
    n, dt = 2**20, 0.005
    x = rng.normal(0.0, pair.density / np.sqrt(dt), n) + np.cumsum(rng.normal(0.0, pair.random_walk * np.sqrt(dt), n))
    f, one_sided = welch(x, fs=1 / dt, nperseg=4096, detrend="linear")
    keep = (f > 2.0) & (f < 0.45 / dt)  # above the walk's detrending, below Nyquist's edge
    measured, stated = one_sided[keep] / 2, pair.model.sampled_psd(f[keep], dt)
    ratio = measured / stated
    assert abs(np.median(ratio) - 1) < 0.03, np.median(ratio)
    assert np.all(np.abs(ratio - 1) < 0.2)  # 2 x 511 blocks: each ordinate within 20 %
