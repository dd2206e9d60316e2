"""The guarantee of PSD bounding, checked by covariance analysis (paper Eq. 4-5, 10, 23, Appendix B)."""

import numpy as np
import pytest
import scipy.signal as ss
from scipy.stats import chi2

from tropobound.noise.kalman import (
    bound_check,
    check_coordinates,
    driven_outer_sum,
    error_covariance_from_psd,
    error_covariance_from_series,
    error_impulse_response,
    error_moments_from_series,
    fogm_truth,
    gnss_example,
    joint_covariance,
    riccati,
    steady_state,
    tropo_covariance,
    truth_state_space,
)
from tropobound.noise.models import FOGM, Flicker, RandomWalk, SumModel, WhiteNoise

DT = 300.0
F_GRID = np.linspace(0, 0.5 / DT, 4001)


def actual(ex, gains, components, white=0.0):
    return joint_covariance(ex.design, gains, fogm_truth(components, DT, white), ex.tropo_index)


@pytest.mark.parametrize("ins", [False, True])
def test_bounded_truth_is_bounded_every_step(ins):
    model = FOGM(0.09, 20 * 3600.0)
    ex = gnss_example(model, DT, ins=ins)
    true = [FOGM(0.05, 12 * 3600.0), FOGM(0.01, 2 * 3600.0)]
    # the premise: the truth's PSD lies under the model's at every frequency
    assert np.all(sum(c.sampled_psd(F_GRID, DT) for c in true) <= model.sampled_psd(F_GRID, DT))
    Ks, Pp = riccati(ex.design, 300)
    Pa = actual(ex, Ks, true)
    lam, _, ratio = bound_check(Pa, Pp)
    assert np.all(lam <= 1e-9 * np.abs(Pp).max()), lam.max()
    assert np.all(ratio <= 1 + 1e-9)
    # several outputs: every named output and a random combination
    d = np.random.default_rng(0).standard_normal(ex.design.n)
    for v in list(ex.outputs.values()) + [d]:
        assert np.all(np.einsum("i,kij,j->k", v, Pa, v) <= np.einsum("i,kij,j->k", v, Pp, v) * (1 + 1e-9))
    # time-invariant (steady-state) filter too
    K, P_ss = steady_state(ex.design)
    steady = np.broadcast_to(K, (300,) + K.shape)
    Pa_ss = actual(ex, steady, true)
    # the design's own covariance under the same steady-state gains, from the same start
    Pp_ss = actual(ex, steady, [FOGM(0.09, 20 * 3600.0)])
    np.testing.assert_allclose(Pp_ss[-1], P_ss, rtol=1e-6, atol=1e-10)
    lam_ss, _, _ = bound_check(Pa_ss, Pp_ss)
    assert np.all(lam_ss <= 1e-9 * np.abs(Pp_ss).max())


@pytest.mark.parametrize("tau_true_h,tau_model_h,min_ratio", [(2, 20, 1.5), (20, 2, 1.005)])
def test_check_can_fail_with_right_variance_wrong_psd(tau_true_h, tau_model_h, min_ratio):
    """Same sigma, wrong tau: the model's PSD fails to bound the truth somewhere, and the check finds
    a combination whose actual variance exceeds the prediction. A tau too long under-bounds the high
    frequencies, which this filter passes (a large violation); a tau too short under-bounds the low
    frequencies, which it mostly rejects (a small violation, during the transient)."""
    truth_model, model = FOGM(0.09, tau_true_h * 3600.0), FOGM(0.09, tau_model_h * 3600.0)
    assert np.any(truth_model.sampled_psd(F_GRID, DT) > model.sampled_psd(F_GRID, DT))
    ex = gnss_example(model, DT)
    Ks, Pp = riccati(ex.design, 400)
    Pa = actual(ex, Ks, [truth_model])
    lam, d, ratio = bound_check(Pa, Pp)
    k = int(np.argmax(ratio))
    assert lam[k] > 0 and ratio[k] > min_ratio
    worst = d[k]
    assert worst @ Pa[k] @ worst > worst @ Pp[k] @ worst


def monte_carlo_errors(ex, Ks, truth, R_true, rng, runs):
    """Filter errors of ``runs`` simulated runs: the design's other states as modelled, the tropospheric state
    replaced by the truth's output, ranging noise ``R_true``; the filter with gains ``Ks`` from zero."""
    d, t = ex.design, ex.tropo_index
    Q_rest = d.Q.copy()
    Q_rest[t, t] = 0.0
    P0_rest = d.P0.copy()
    P0_rest[t, t] = 0.0
    eps = 1e-30 * np.eye(d.n)
    Lq, L0, Lr = np.linalg.cholesky(Q_rest + eps), np.linalg.cholesky(P0_rest + eps), np.linalg.cholesky(R_true)
    Ln, Ls0 = np.sqrt(np.diag(truth.Q)), np.sqrt(np.diag(truth.P0))
    errs = np.empty((runs, d.n))
    for r in range(runs):
        x = L0 @ rng.standard_normal(d.n)
        s = Ls0 * rng.standard_normal(truth.n)
        xh = np.zeros(d.n)
        for k in range(Ks.shape[0]):
            if k:
                x = d.F @ x + Lq @ rng.standard_normal(d.n)
                s = truth.F @ s + Ln * rng.standard_normal(truth.n)
            x[t] = float((truth.H @ s)[0])  # the true tropospheric error
            z = d.H @ x + Lr @ rng.standard_normal(R_true.shape[0])
            pred = d.F @ xh if k else np.zeros(d.n)
            xh = pred + Ks[k] @ (z - d.H @ pred)
        errs[r] = xh - x
    return errs


def assert_within_chi2(ex, errs, Pa):
    runs = errs.shape[0]
    lo, hi = chi2.ppf([0.0005, 0.9995], runs) / runs
    for name, v in ex.outputs.items():
        sample = np.mean((errs @ v) ** 2)
        assert lo * (v @ Pa @ v) <= sample <= hi * (v @ Pa @ v), (name, sample / (v @ Pa @ v))


@pytest.mark.parametrize(
    "components,white",
    [
        ([FOGM(0.05, 5 * 3600.0)], 1e-4),
        ([FOGM(0.04, 2 * 3600.0), FOGM(0.03, 30 * 3600.0)], 0.0),
        ([FOGM(0.05, 5 * 3600.0), RandomWalk(2e-5)], 0.0),
    ],
)
def test_joint_covariance_matches_monte_carlo(components, white):
    """A few hundred runs of FOGMs, sums, white and random-walk truths; chi-square tolerance."""
    rng = np.random.default_rng(7)
    model = FOGM(0.09, 20 * 3600.0)
    ex = gnss_example(model, DT)
    truth = fogm_truth(components, DT, white)
    steps, runs = 60, 400
    Ks, _ = riccati(ex.design, steps)
    Pa = joint_covariance(ex.design, Ks, truth, ex.tropo_index)[-1]
    assert_within_chi2(ex, monte_carlo_errors(ex, Ks, truth, ex.design.R, rng, runs), Pa)


def test_transfer_function_equals_lyapunov_and_bounds():
    """Eq. 4/5: the PSD route gives the same covariance as the state-space route, and bounds."""
    model = FOGM(0.09, 20 * 3600.0)
    ex = gnss_example(model, DT)
    K, P = steady_state(ex.design)
    P_t, P_r = tropo_covariance(ex, K, model, DT)
    np.testing.assert_allclose(P_t + P_r, P, rtol=1e-6, atol=1e-12)
    h = error_impulse_response(ex, K, 3000)
    P_psd = error_covariance_from_psd(h, F_GRID, model.sampled_psd(F_GRID, DT), DT)
    np.testing.assert_allclose(P_psd, P_t, rtol=2e-3, atol=1e-9)
    true = FOGM(0.06, 12 * 3600.0).sampled_psd(F_GRID, DT)
    assert np.all(true <= model.sampled_psd(F_GRID, DT))
    P_true = error_covariance_from_psd(h, F_GRID, true, DT)
    lam, _, _ = bound_check(P_true + P_r, P)
    assert lam <= 0


@pytest.mark.parametrize(("N", "L", "n"), [(9, 4, 1), (60, 7, 3), (2000, 31, 5)])
def test_driven_outer_sum_is_the_explicit_sum(N, L, n):
    """sum_{k=L}^{N-1} e[k] e[k]^T of e[k] = sum_l h[l] u[k-l], against the double loop (no FFT)."""
    rng = np.random.default_rng(N)
    u, h = rng.standard_normal(N), rng.standard_normal((L, n))
    e = np.array([sum(h[l] * u[k - l] for l in range(L)) for k in range(L, N)])
    np.testing.assert_allclose(driven_outer_sum(h, u), e.T @ e, rtol=1e-12, atol=1e-12 * np.abs(e.T @ e).max())
    with pytest.raises(ValueError, match="more than 2 L"):
        driven_outer_sum(h, u[: 2 * L])


def test_series_drive_splits_runs_and_bridges_short_gaps():
    """Gaps up to max_gap are interpolated; a longer gap starts a new run whose transient is dropped too."""
    rng = np.random.default_rng(5)
    L, n = 20, 3
    h = rng.standard_normal((L, n))
    u = rng.standard_normal(700)
    u[100:105] = np.nan  # bridged
    u[400:430] = np.nan  # splits
    P, used = error_covariance_from_series(h, u, max_gap=12)
    x = u - np.nanmean(u)
    runs = [np.interp(np.arange(400), np.flatnonzero(np.isfinite(x[:400])), x[:400][np.isfinite(x[:400])]), x[430:]]
    outs = [ss.convolve(r[:, None], h, method="direct")[L : r.size] for r in runs]
    assert used == sum(o.shape[0] for o in outs) == 700 - 30 - 2 * L
    ref = sum(o.T @ o for o in outs) / used
    np.testing.assert_allclose(P, ref, rtol=1e-11, atol=1e-12 * np.abs(ref).max())


def test_mean_kept_moment_from_the_same_pass_equals_driving_with_the_mean():
    """error_moments_from_series: the mean-kept second moment, derived from the mean-removed pass (window
    sums of the input), equals the sum of outer products of the directly convolved error with the mean kept."""
    rng = np.random.default_rng(8)
    L, n = 15, 2
    h = rng.standard_normal((L, n))
    u = 0.3 + rng.standard_normal(500)  # a mean to keep
    u[200:204] = np.nan  # bridged
    u[300:330] = np.nan  # splits the series in two runs
    ((P0, Pk, used),) = error_moments_from_series((h,), u, max_gap=12)
    ok = np.isfinite(u[:300])
    runs = [np.interp(np.arange(300), np.flatnonzero(ok), u[:300][ok]), u[330:]]
    outs = [ss.convolve(r[:, None], h, method="direct")[L : r.size] for r in runs]
    ref = sum(o.T @ o for o in outs) / used
    np.testing.assert_allclose(Pk, ref, rtol=1e-11, atol=1e-12 * np.abs(ref).max())
    P_removed, _ = error_covariance_from_series(h, u, max_gap=12)
    np.testing.assert_allclose(P0, P_removed, rtol=0, atol=0)
    assert not np.allclose(Pk, P0)  # the mean's response is there


def test_series_drive_matches_psd():
    rng = np.random.default_rng(3)
    model = FOGM(0.09, 20 * 3600.0)
    ex = gnss_example(model, DT)
    K, _ = steady_state(ex.design)
    h = error_impulse_response(ex, K, 3000)
    true = FOGM(0.05, 4 * 3600.0)
    phi, q = true.discrete(DT)
    n = 400000
    u = ss.lfilter([1], [1, -phi], rng.standard_normal(n) * np.sqrt(q))
    u[rng.random(n) < 0.02] = np.nan
    P_series, used = error_covariance_from_series(h, u)
    P_psd = error_covariance_from_psd(h, F_GRID, true.sampled_psd(F_GRID, DT), DT)
    t = ex.tropo_index
    assert used > 0.9 * n
    assert P_series[t, t] == pytest.approx(P_psd[t, t], rel=0.1)


@pytest.mark.slow
def test_flicker_input_stable_output_matches_monte_carlo():
    """Section 5.2.1: an unstable (1/f) input, a stable filter output; Eq. 23 vs Monte Carlo."""
    rng = np.random.default_rng(11)
    model = FOGM(0.09, 20 * 3600.0)
    ex = gnss_example(model, DT)
    K, _ = steady_state(ex.design)
    h = error_impulse_response(ex, K, 4000)
    n, runs, sigma_f = 2**15, 60, 0.004
    f = np.fft.rfftfreq(n, DT)
    fl = Flicker(sigma_f)
    # band-limited 1/f: the PSD on the simulation grid, zero at 0 Hz
    psd = np.where(f > 0, fl.psd(np.where(f > 0, f, 1.0)), 0.0)
    P_an = error_covariance_from_psd(h, f, psd, DT)
    t = ex.tropo_index
    vals = []
    for _ in range(runs):
        spec = np.sqrt(psd * n / DT / 2) * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
        u = np.fft.irfft(spec, n)
        e = fftconvolve_last(u, h[:, t])
        vals.append(np.mean(e[h.shape[0] :] ** 2))
    mc = np.mean(vals)
    se = np.std(vals, ddof=1) / np.sqrt(runs)
    assert abs(mc - P_an[t, t]) < 4 * se + 0.05 * P_an[t, t], (mc, P_an[t, t], se)


def fftconvolve_last(u, hcol):
    from scipy.signal import fftconvolve

    return fftconvolve(np.concatenate([u, u]), hcol)[u.size : 2 * u.size]  # circular (periodic input)


def test_verify_fleet_holds_and_breaks():
    """The workflow's verify step on two measured FOGM stations: holds with a bounding model, and
    reports the break when the model's sigma is too small."""
    import pandas as pd

    from tropobound.stages.verify import verify_fleet
    from tropobound.synthetic.fleet import generate_fleet

    ds, truth = generate_fleet(seed=5, n_stations=2, days=40, storm_station=None, seasonal_fraction=0.0)
    ds.attrs["sample_interval_s"] = DT
    segs = pd.DataFrame(
        {
            "station": ["S000", "S001"],
            "segment": [0, 0],
            "first_index": [0, 0],
            "n_samples": [ds.sizes["time"]] * 2,
            "category": ["wss", "wss"],
            "in_envelope": [True, True],
        }
    )
    f = np.linspace(0, 0.5 / DT, 1729)
    env_psd = np.max([FOGM(t.sigma_m, t.tau_s).sampled_psd(f, DT) + t.white_sigma_m**2 * DT for t in truth], axis=0)
    import xarray as xr

    env = xr.Dataset({"envelope": ("frequency", env_psd)}, coords={"frequency": f})
    from tropobound.noise.bound import fit_fogm

    fit = fit_fogm(env_psd, f, DT)
    summary, rec = verify_fleet(ds, segs, env, fit.model, DT)
    assert rec["holds"] and rec["worst_tropo_ratio"] < 1
    assert set(summary["output"]) == {"east", "north", "up", "clock", "zenith_tropo", "worst_combination"}
    assert set(summary["station"]) == {"S000", "S001", "envelope"}
    summary, rec = verify_fleet(ds, segs, env, FOGM(0.5 * fit.sigma, fit.tau), DT)
    assert not rec["holds"] and rec["worst_ratio"] > 1 and rec["worst_tropo_ratio"] > 1


# FOGM + white (bound.model: fogm_white): the white part is measurement noise common to all satellites

FW = SumModel((WhiteNoise(4e-4 * DT), FOGM(0.08, 10 * 3600.0)))  # white: 2 cm sd per sample


def test_fogm_white_design_carries_white_in_r():
    ex = gnss_example(FW, DT)
    w = FW.components[0].variance(DT)
    assert ex.white_var == w
    np.testing.assert_allclose(ex.design.R - ex.R_rest, w * ex.mapping @ ex.mapping.T, rtol=1e-12)
    with pytest.raises(ValueError, match="a FOGM, optionally plus a random walk, or a random walk alone"):
        gnss_example(SumModel((FOGM(0.05, 3600.0), FOGM(0.05, 7200.0))), DT)
    walk = gnss_example(RandomWalk(1e-5), DT)  # RTKLIB's tropospheric state: compared in check coordinates
    assert walk.check is not None and walk.design.F[walk.tropo_index, walk.tropo_index] == 1.0


@pytest.mark.parametrize("model", [FOGM(0.09, 20 * 3600.0), FW])
def test_split_equals_riccati_in_check_coordinates(model):
    """The Lyapunov split (tropospheric part + exactly modelled rest) is the filter's own steady-state
    covariance, seen with the tropospheric state against the whole residual; the PSD route agrees."""
    ex = gnss_example(model, DT)
    K, P = steady_state(ex.design)
    P_t, P_r = tropo_covariance(ex, K, model, DT)
    np.testing.assert_allclose(P_t + P_r, check_coordinates(ex, K, P), rtol=1e-6, atol=1e-12)
    h = error_impulse_response(ex, K, 3000)
    P_psd = error_covariance_from_psd(h, F_GRID, model.sampled_psd(F_GRID, DT), DT)
    np.testing.assert_allclose(np.diag(P_psd), np.diag(P_t), rtol=2e-3)


def test_fogm_white_truth_equals_model_every_step():
    """The truth being the model itself, the actual covariance (true ranging noise R_rest, the white part
    in the truth) equals the Riccati prediction at every step, in check coordinates."""
    ex = gnss_example(FW, DT)
    Ks, Pp = riccati(ex.design, 200)
    truth = truth_state_space(FW, DT)
    Pa = joint_covariance(ex.design, Ks, truth, ex.tropo_index, R=ex.R_rest)
    np.testing.assert_allclose(Pa, check_coordinates(ex, Ks, Pp), rtol=1e-8, atol=1e-12)


def test_fogm_white_bounded_and_broken_truths():
    """A truth under the FOGM + white PSD is bounded at every step; one whose white part exceeds the
    model's (more high-frequency power than the bound) is not."""
    ex = gnss_example(FW, DT)
    Ks, Pp = riccati(ex.design, 300)
    Pc = check_coordinates(ex, Ks, Pp)
    w = FW.components[0].variance(DT)
    under = ([FOGM(0.05, 6 * 3600.0), FOGM(0.02, 3 * 3600.0)], 0.5 * w)
    over = ([FOGM(0.01, 6 * 3600.0)], 20.0 * w)
    for (comps, white), holds in ((under, True), (over, False)):
        true_psd = sum(c.sampled_psd(F_GRID, DT) for c in comps) + white * DT
        assert np.all(true_psd <= FW.sampled_psd(F_GRID, DT)) == holds
        Pa = joint_covariance(ex.design, Ks, fogm_truth(comps, DT, white), ex.tropo_index, R=ex.R_rest)
        _, _, ratio = bound_check(Pa, Pc)
        assert (ratio.max() <= 1 + 1e-9) == holds, ratio.max()


def test_fogm_white_filter_matches_monte_carlo():
    """Simulated filter runs with a FOGM + white truth, the white part a common zenith error mapped to
    every satellite: the sample error variances lie within chi-square limits of joint_covariance."""
    rng = np.random.default_rng(12)
    ex = gnss_example(FW, DT)
    d, t = ex.design, ex.tropo_index
    steps, runs = 60, 400
    Ks, _ = riccati(d, steps)
    truth = truth_state_space(FW, DT)
    Pa = joint_covariance(d, Ks, truth, t, R=ex.R_rest)[-1]
    assert_within_chi2(ex, monte_carlo_errors(ex, Ks, truth, ex.R_rest, rng, runs), Pa)


# white + FOGM + random walk (the composite bound of unstable fleets): two tropospheric states, summed in the check

WFR = SumModel((WhiteNoise(1e-4 * DT), FOGM(0.05, 6 * 3600.0), RandomWalk(2e-5)))


@pytest.mark.parametrize("ins", [False, True])
def test_random_walk_design_tracks_a_constant_and_its_split_matches_eq4(ins):
    """A filter modelling a random walk has no steady-state error to a constant residual (H(0) = 0), and its
    tropospheric prediction (Riccati less the rest) equals Eq. 4's integral of |H|^2 times the model's PSD."""
    from tropobound.noise.kalman import error_impulse_response
    from tropobound.stages.verify import _taps

    ex = gnss_example(WFR, DT, ins=ins)
    assert ex.check is not None and ex.check.shape == (ex.design.n - 1, ex.design.n)
    K, _ = steady_state(ex.design)
    np.testing.assert_allclose(error_impulse_response(ex, K, 50000).sum(axis=0), 0.0, atol=1e-9)
    h = error_impulse_response(ex, K, _taps(ex, K))
    P_t, P_r = tropo_covariance(ex, K, WFR, DT)
    nfft = 2**19  # Eq. 4 on a fine grid, H(f) by FFT (the random walk's PSD is finite times |H|^2 -> 0 at 0 Hz)
    Hf = np.fft.rfft(h, n=nfft, axis=0)[1:]
    f = np.fft.rfftfreq(nfft, DT)[1:]
    S = WFR.sampled_psd(f, DT)
    P_q = 2 * np.trapezoid(np.einsum("fi,fj,f->fij", Hf, Hf.conj(), S).real, f, axis=0)
    np.testing.assert_allclose(np.diag(P_q), np.diag(P_t), rtol=2e-3)
    assert np.all(np.linalg.eigvalsh(P_r) > -1e-15)


def test_random_walk_design_reduces_to_the_fogm_one_without_the_walk():
    """The check-coordinate impulse response equals the FOGM recursion when there is one state."""
    from tropobound.noise.kalman import error_impulse_response

    ex = gnss_example(FOGM(0.05, 6 * 3600.0), DT)
    K, _ = steady_state(ex.design)
    h1 = error_impulse_response(ex, K, 400)
    general = gnss_example(FOGM(0.05, 6 * 3600.0), DT)
    object.__setattr__(general, "check", np.eye(ex.design.n))
    h2 = error_impulse_response(general, K, 400)
    np.testing.assert_allclose(h2, h1, rtol=1e-10, atol=1e-14)


def test_one_joseph_update_serves_one_filter_and_a_stack():
    """joseph_update on a stack of filters equals it filter by filter, and equals the textbook form
    P = (I - K H) Pm: the update riccati, steady_state and mission_variances share."""
    from tropobound.noise.kalman import joseph_update

    rng = np.random.default_rng(3)
    A = rng.standard_normal((4, 3, 3))
    Pm = A @ np.swapaxes(A, -1, -2) + 0.1 * np.eye(3)
    H = rng.standard_normal((4, 2, 3))
    R = np.stack([np.diag(rng.uniform(0.1, 1.0, 2)) for _ in range(4)])
    K, P = joseph_update(Pm, H, R)
    for i in range(4):
        k, p = joseph_update(Pm[i], H[i], R[i])
        np.testing.assert_allclose(K[i], k, rtol=1e-12)
        np.testing.assert_allclose(P[i], p, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(p, (np.eye(3) - k @ H[i]) @ Pm[i], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(p, p.T, rtol=0, atol=0)
