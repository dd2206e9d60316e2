import numpy as np
import pytest
from scipy.integrate import quad

from tropobound.noise.models import FOGM, Flicker, RandomWalk, SumModel, WhiteNoise, fogm_discrete


def aliased(psd, f, dt, n=200000):
    k = np.arange(-n, n + 1)[:, None]
    return psd(np.asarray(f)[None, :] + k / dt).sum(axis=0)


def test_fogm_table1_form():
    m = FOGM(0.09, 20 * 3600.0)
    f = np.geomspace(1e-8, 1e-2, 50)
    table1 = (2 / m.tau) * m.sigma**2 / ((2 * np.pi * f) ** 2 + 1 / m.tau**2)
    np.testing.assert_allclose(m.psd(f), table1, rtol=1e-13)


def test_fogm_psd_is_transform_of_acf():
    m = FOGM(0.05, 3600.0)
    for f in (0.0, 1e-5, 1e-4, 1e-3):
        val = 2 * quad(lambda t, f=f: m.acf(t) * np.cos(2 * np.pi * f * t), 0, 60 * m.tau, limit=2000)[0]
        assert val == pytest.approx(float(m.psd(f)), rel=1e-6)


@pytest.mark.parametrize("tau,dt", [(3600.0, 300.0), (20 * 3600.0, 300.0), (100.0, 60.0)])
def test_fogm_sampled_psd_is_aliased_sum(tau, dt):
    m = FOGM(0.05, tau)
    f = np.linspace(0, 0.5 / dt, 37)
    np.testing.assert_allclose(m.sampled_psd(f, dt), aliased(m.psd, f, dt), rtol=2e-5)


def test_fogm_sampled_psd_integrates_to_variance():
    m, dt = FOGM(0.07, 5000.0), 300.0
    var = quad(lambda f: m.sampled_psd(f, dt), -0.5 / dt, 0.5 / dt, limit=500, points=[0.0])[0]
    assert var == pytest.approx(m.sigma**2, rel=1e-8)


def test_fogm_discrete_parameters():
    phi, q = fogm_discrete(0.09, 72000.0, 300.0)
    assert phi == pytest.approx(np.exp(-300 / 72000.0), rel=1e-15)
    assert q / (1 - phi**2) == pytest.approx(0.09**2, rel=1e-12)
    assert FOGM(0.09, 72000.0).discrete(300.0) == (phi, q)


def test_random_walk_sampled_is_aliased_sum():
    m, dt = RandomWalk(1e-4), 0.008
    f = np.linspace(1.0, 0.5 / dt, 23)
    np.testing.assert_allclose(m.sampled_psd(f, dt), aliased(m.psd, f, dt, 20000), rtol=1e-4)
    assert m.discrete(dt) == (1.0, pytest.approx(1e-8 * dt))


def test_white_and_flicker_and_sum():
    w = WhiteNoise.from_n0(2e-6)
    assert w.level == 1e-6 and w.variance(0.01) == pytest.approx(1e-4)
    fl = Flicker(1e-3)
    f = np.array([0.1, 1.0, 10.0])
    np.testing.assert_allclose(fl.psd(f), 1e-6 / (2 * np.pi * f))
    s = SumModel((w, fl, RandomWalk(1e-5), FOGM(1e-3, 100.0)))
    np.testing.assert_allclose(
        s.sampled_psd(f, 0.01),
        w.psd(f) + fl.psd(f) + RandomWalk(1e-5).sampled_psd(f, 0.01) + FOGM(1e-3, 100.0).sampled_psd(f, 0.01),
    )


# the noise-model interface: the state-space form is the sampled process


def _state_space_psd(d, f, dt):
    """Two-sided PSD (u**2/Hz) of y = H s + v: dt (H G Q G^H H^T + R), G = (z I - F)^-1."""
    out = np.full(f.shape, d.R * dt)
    for i, fi in enumerate(f):
        z = np.exp(2j * np.pi * fi * dt)
        if d.n:
            G = np.linalg.inv(z * np.eye(d.n) - d.F)
            out[i] += dt * float(np.real(d.H @ G @ d.Q @ G.conj().T @ d.H.T)[0, 0])
    return out


@pytest.mark.parametrize(
    "model",
    [
        FOGM(0.09, 20 * 3600.0),
        WhiteNoise(0.02),
        RandomWalk(1e-5),
        SumModel((WhiteNoise(0.02), FOGM(0.09, 7200.0))),
        SumModel((WhiteNoise(1e-6), FOGM(1e-3, 30.0), RandomWalk(1e-5))),
    ],
    ids=lambda m: type(m).__name__,
)
def test_state_space_form_has_the_sampled_psd(model):
    from tropobound.noise.models import NoiseModel, model_components, model_from_components

    dt = 300.0
    f = np.linspace(0.0, 0.5 / dt, 257)[1:]  # a random walk has no PSD at 0 Hz
    d = model.state_space(dt)
    assert isinstance(model, NoiseModel) and d.H.shape == (1, d.n)
    np.testing.assert_allclose(_state_space_psd(d, f, dt), model.sampled_psd(f, dt), rtol=1e-9)
    assert model_from_components(model_components(model)) == model


def test_flicker_has_no_state_space_and_unknown_records_are_refused():
    from tropobound.noise.models import model_from_components

    with pytest.raises(TypeError, match="no finite-dimensional"):
        Flicker(1e-3).state_space(1.0)
    with pytest.raises(ValueError, match="unknown noise-model component"):
        model_from_components([{"kind": "pink", "sigma": 1.0}])


def test_allan_variance_of_any_model_with_a_psd():
    """A model known only by its PSD goes through the IEEE 952 integral; it agrees with the closed form."""
    from tropobound.noise.allan import model_avar

    class Shaped:
        def psd(self, f):
            return FOGM(0.01, 50.0).psd(f)

    T = np.geomspace(1.0, 1e3, 7)
    np.testing.assert_allclose(model_avar(Shaped(), T), model_avar(FOGM(0.01, 50.0), T), rtol=2e-4)
