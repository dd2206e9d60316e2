"""Calibrated coverage (stages.coverage: leave one out, split-conformal lift) and lifted bounds (models.scaled)."""

import numpy as np
import pytest
import xarray as xr
from scipy import stats

from tropobound.config_types import section
from tropobound.errors import ConfigError
from tropobound.noise.models import FOGM, RandomWalk, SumModel, WhiteNoise, scaled
from tropobound.stages.coverage import (
    calibrate,
    conformal_rank,
    coverage_record,
    held_out_envelopes,
    leave_one_out,
    lift_at,
    price_curve,
    record_years,
    spread_shape,
    unit_rows,
    units_table,
)
from tropobound.stages.fit import fit_bound_model

DT = 300.0
BOUND = section(
    "bound",
    {"model": "fogm", "tau_criterion": "min_sigma", "tau_s": None, "tau_grid": {"min_s": 600, "max_s": 1e6, "n": 60}},
)


@pytest.mark.parametrize(
    "model",
    [
        FOGM(0.1, 3600.0),
        WhiteNoise(2e-4),
        RandomWalk(1e-5),
        SumModel((WhiteNoise(1e-4), FOGM(0.2, 7200.0), RandomWalk(3e-6))),
    ],
)
@pytest.mark.parametrize("db", [0.0, 0.5, 3.0])
def test_scaled_raises_the_psd_by_exactly_db(model, db):
    f = np.linspace(1e-6, 0.5 / DT, 200)
    g = 10 ** (db / 10)
    np.testing.assert_allclose(scaled(model, db).sampled_psd(f, DT), g * model.sampled_psd(f, DT), rtol=1e-13)
    a, b = model.state_space(DT), scaled(model, db).state_space(DT)
    np.testing.assert_array_equal(a.F, b.F)  # phi (tau) kept
    np.testing.assert_allclose(b.Q, g * a.Q, rtol=1e-13)
    np.testing.assert_allclose(b.R, g * a.R, rtol=1e-13)


def test_held_out_envelopes_reduce_to_the_fleet_envelope_and_years_by_midpoint():
    from tropobound.io.residuals import validate_residuals
    from tropobound.stages.spectra import SpectralParams, batch_envelope, batch_spectra
    from tropobound.synthetic.fleet import generate_fleet

    ds, _ = generate_fleet(seed=5, n_stations=5, days=30, storm_station=2)
    valid = validate_residuals(ds, "t", min_valid=10)
    spectra = batch_spectra(valid, SpectralParams(3 * 3600.0, 6 * 3600.0, confidence=0.9))
    t0 = valid["time"].values[0]
    ho = held_out_envelopes(spectra, t0)
    eq13 = ho["constraint_grid"].values == "eq13"
    np.testing.assert_array_equal(
        ho["held_out_envelope"].values.max(axis=(0, 1))[eq13], batch_envelope(spectra)["envelope"].values
    )
    assert np.all(ho["held_out_envelope"].values[..., ~eq13] == -np.inf)  # no unstable segment here
    # a fake one-year-on start puts every segment in record year -1 ... and the mid-point decides
    start = np.array(["2019-01-01T00", "2019-12-31T00", "2019-12-20T00"], dtype="datetime64[s]")
    end = np.array(["2019-02-01T00", "2020-01-10T00", "2020-01-04T00"], dtype="datetime64[s]")
    np.testing.assert_array_equal(record_years(start, end, np.datetime64("2019-01-01T00", "s")), [0, 1, 0])
    split, labels, years, rows = unit_rows([ho], by_year=True)  # one record year: the units are stations
    assert split == "station" and labels == [str(s) for s in ho["station"].values] and set(years) == {-1}
    np.testing.assert_array_equal(rows.max(axis=0)[eq13], batch_envelope(spectra)["envelope"].values)


def test_inflated_fits_keep_tau_and_raise_the_margin():
    from tropobound.noise.bound import fit_composite
    from tropobound.stages.fit import inflated

    f = np.linspace(0, 0.5 / DT, 100)
    env = FOGM(0.1, 3600.0).sampled_psd(f, DT) + 1e-3
    for kind in ("fogm", "fogm_white"):
        fit = fit_bound_model(env, f, DT, BOUND, kind)
        up = inflated(fit, 2.0, env, f, DT)
        assert up.tau == fit.tau and up.sigma == pytest.approx(fit.sigma * 10 ** (2 / 20), rel=1e-13)
        assert up.min_margin_db == pytest.approx(fit.min_margin_db + 2.0, abs=1e-9)
        np.testing.assert_allclose(up.model.sampled_psd(f, DT), 10**0.2 * fit.model.sampled_psd(f, DT), rtol=1e-13)
    comp = fit_composite(env[1:], f[1:], DT, [3600.0, 7200.0])
    c2 = comp.inflated(1.0, env[1:], f[1:], DT)
    assert c2.tau_g == comp.tau_g and c2.min_margin_db == pytest.approx(comp.min_margin_db + 1.0, abs=1e-9)
    np.testing.assert_allclose(c2.model.sampled_psd(f[1:], DT), 10**0.1 * comp.model.sampled_psd(f[1:], DT), rtol=1e-13)


def _fogm_fit(f):
    def fit(e):
        b = fit_bound_model(e, f, DT, BOUND, "fogm")
        return b.model, b.model.sampled_psd(f, DT)

    return fit


def _curves(rng, n, nf, S):
    """Exchangeable station envelopes: chi-square(10) estimates of the same PSD ``S``."""
    return S[None, :] * rng.chisquare(10, size=(n, nf)) / 10


def test_leave_one_out_is_the_envelope_of_the_others(rng):
    rows = rng.integers(0, 6, size=(7, 40)).astype(float)  # many ties
    rows[2, 5] = -np.inf
    full, others = leave_one_out(rows)
    np.testing.assert_array_equal(full, rows.max(axis=0))
    for i in range(rows.shape[0]):
        brute = np.delete(rows, i, axis=0).max(axis=0)
        np.testing.assert_array_equal(others.get(i, full), brute)
        assert (i in others) == bool(np.any(brute < full))  # refitted exactly when it alone sets the envelope


@pytest.mark.parametrize(
    ("n", "level", "rank"), [(4, 0.8, 4), (4, 0.95, 5), (100, 0.95, 96), (19, 0.95, 19), (99, 0.99, 99)]
)
def test_conformal_rank(n, level, rank):
    assert conformal_rank(n, level) == rank


def test_scores_lift_and_level_reached_on_exact_values():
    """Identity fit (the bound is the training envelope): the scores are exact ratios of rows."""
    f = np.arange(4.0)
    rows = np.array([[1.0, 2.0, 1.0, 0.5], [1.0, 1.0, 3.0, 0.5], [0.5, 1.0, 1.0, 0.25], [1.0, 1.0, 1.0, 1.0]])
    identity = lambda e: (None, e)  # noqa: E731
    cal = calibrate(rows, list("abcd"), identity, f, split="station", coverage=0.3, confidence=0.75)
    score = {u.unit: u.score_db for u in cal.units}
    # a: alone at f1 (2 over the others' 1); b: alone at f2 (3 over 1); d: alone at f3 (1 over 0.5); c sets nothing
    assert score["a"] == pytest.approx(10 * np.log10(2)) and score["b"] == pytest.approx(10 * np.log10(3))
    assert score["d"] == pytest.approx(10 * np.log10(2)) and score["c"] == pytest.approx(10 * np.log10(0.5 / 1.0))
    assert [u.sets_envelope for u in cal.units] == [True, True, False, True]
    # Wilks: the 3rd of 4 is the first with P(Binom(4, 0.3) <= k - 1) >= 0.75 (0.24, 0.65, 0.92)
    assert cal.method == "rank" and cal.rank == 3 and cal.quantile_db == pytest.approx(10 * np.log10(2))
    assert cal.applied_db == cal.quantile_db and not cal.warning and not cal.corrected
    assert cal.reached == pytest.approx(stats.beta.ppf(0.25, 3, 2)) and cal.reached >= 0.3
    low = calibrate(rows, list("abcd"), identity, f, split="station", coverage=0.1, confidence=0.6)  # rank 1: c
    assert low.rank == 1 and low.quantile_db < 0 and low.applied_db == 0.0  # the paper's floor
    assert low.reached == pytest.approx(stats.beta.ppf(0.4, 1, 4))
    table = units_table([cal])
    assert list(table["unit"]) == ["b", "a", "d", "c"] and list(table["covered"]) == [False, True, True, True]
    assert table["corrected_score_db"].isna().all()  # nothing corrected: the column says so, not the raw score
    rec = coverage_record(cal)
    assert rec["coverage_requested"] == 0.3 and rec["n_units"] == 4 and rec["held_out"] == "station"
    assert rec["confidence"] == 0.75 and rec["coverage_method"] == "rank" and rec["about"] == "estimated PSD"
    assert (
        "a new station of the same population has an estimated PSD below the bound at every frequency"
        in (rec["statement"])
    )
    assert "with 75.0 % confidence" in rec["statement"] and "the 3rd of 4 scores" in rec["statement"]
    assert rec["units_setting_envelope"] == 3 and rec["units_covered"] == 3


def test_a_level_four_units_cannot_support_is_said_or_refused():
    f = np.arange(3.0)
    rows = np.array([[1.0, 2.0, 1.0], [2.0, 1.0, 1.0], [1.0, 1.0, 2.0], [1.0, 1.0, 1.5]])
    cal = calibrate(rows, list("abcd"), lambda e: (None, e), f, split="station", coverage=0.95)
    assert cal.method == "largest" and cal.applied_db == pytest.approx(10 * np.log10(2))  # the largest score
    assert cal.reached == pytest.approx(0.05 ** (1 / 4)) == cal.reachable  # 0.473 with 95 % confidence
    assert "cannot be supported with 0.95 confidence by 4 units" in cal.warning and "needs at least 59" in cal.warning
    with pytest.raises(ConfigError, match="bound.coverage_strict"):
        calibrate(rows, list("abcd"), lambda e: (None, e), f, split="station", coverage=0.95, strict=True)
    with pytest.raises(ConfigError, match=r"bound.coverage.*needs at least 60.*integrity level is refused"):
        calibrate(rows, list("abcd"), lambda e: (None, e), f, split="station", coverage=0.9999)
    one = calibrate(rows[:1], ["a"], lambda e: (None, e), f, split="recording", coverage=0.9, key="imu.bound.coverage")
    assert one.applied_db == 0.0 and one.reached == 0.0 and "nothing can be held out" in one.warning


def test_an_integrity_level_on_100_units_takes_the_tail_and_states_it():
    rng = np.random.default_rng(2)
    nf, n = 60, 100
    f = np.linspace(0, 0.5 / DT, nf)
    S = FOGM(0.1, 4 * 3600.0).sampled_psd(f, DT)
    rows = S[None, :] * 10 ** (rng.normal(0, 1.5, (n, 1)) / 10) * rng.chisquare(200, (n, nf)) / 200
    dof = np.full(rows.shape, 200.0)
    cal = calibrate(rows, [str(i) for i in range(n)], _fogm_fit(f), f, split="station", coverage=0.9999, dof=dof)
    assert cal.method == "tail" and cal.tail is not None and cal.corrected and 0 < cal.kappa < 1
    assert cal.reached == 0.9999 and cal.applied_db == pytest.approx(max(0.0, cal.tail.upper_db))
    assert cal.applied_db > max(u.corrected_db for u in cal.units)  # beyond every unit
    rec = coverage_record(cal)
    assert rec["tail"]["n_exceedances"] == 25 and rec["exceedance"] == pytest.approx(1e-4)
    assert rec["calibration_scores_db"] == sorted(u.corrected_db for u in cal.units)
    assert units_table([cal])["corrected_score_db"].notna().all()
    assert "generalized Pareto tail over the 25 largest of 100" in rec["statement"]
    assert "a true PSD" in rec["statement"] and "99.99 %" in rec["statement"]
    assert (
        "heavy minority" in rec["caveat"]
        and coverage_record(
            calibrate(rows, [str(i) for i in range(n)], _fogm_fit(f), f, split="station", coverage=0.95, dof=dof)
        )["caveat"]
        == ""
    )


def test_the_price_curve_is_each_levels_lift_from_the_same_units_and_refuses_what_they_cannot_bound():
    """The price curve (coverage.json) is lift_at at each level on the calibration's own units: sigma scales by
    10**((lift + margin) / 20); rising with the level; the requested level marked; a level beyond what the units
    support is refused with the units it needs, not priced."""
    rng = np.random.default_rng(2)
    nf, n = 60, 100
    f = np.linspace(0, 0.5 / DT, nf)
    S = FOGM(0.1, 4 * 3600.0).sampled_psd(f, DT)
    rows = S[None, :] * 10 ** (rng.normal(0, 1.5, (n, 1)) / 10) * rng.chisquare(200, (n, nf)) / 200
    cal = calibrate(rows, [str(i) for i in range(n)], _fogm_fit(f), f, split="station", coverage=0.97)
    curve = price_curve(cal, 0.05, 0.5)
    assert [p["level"] for p in curve] == [0.95, 0.97, 0.99, 0.999, 0.9999, 0.99999]
    assert [p["requested"] for p in curve] == [False, True, False, False, False, False]
    for p in curve:
        lift = lift_at(cal.units, p["level"], confidence=0.95).applied_db
        assert p["lift_db"] == pytest.approx(lift) and p["sigma_m"] == pytest.approx(0.05 * 10 ** ((lift + 0.5) / 20))
    assert curve[1]["lift_db"] == pytest.approx(cal.applied_db)
    assert np.all(np.diff([p["sigma_m"] for p in curve]) >= 0) and curve[-1]["method"] == "tail"
    few = calibrate(rows[:30], [str(i) for i in range(30)], _fogm_fit(f), f, split="station", coverage=0.95)
    small = price_curve(few, 0.05, 0.0)
    assert small[0]["method"] == "largest" and "needs at least 59" in small[0]["why"]
    assert all(p["method"] == "refused" and p["sigma_m"] is None and "needs at least 60" in p["why"] for p in small[1:])
    one = price_curve(calibrate(rows[:1], ["0"], _fogm_fit(f), f, split="station", coverage=0.95), 0.05, 0.0)
    assert all(p["method"] == "refused" and p["sigma_m"] is None and "nothing can be held out" in p["why"] for p in one)


@pytest.mark.parametrize("key", ["bound", "imu.bound"])
def test_a_margin_is_a_finite_number_of_db_at_least_zero(key):

    assert section(key).margin_db == 0.0 and section(key, {"margin_db": 1.5}).margin_db == 1.5
    for bad in (-1.0, True, "half", float("inf"), None):
        with pytest.raises(ConfigError, match=f"{key}.margin_db"):
            section(key, {"margin_db": bad})


@pytest.mark.slow
@pytest.mark.parametrize("level", [0.8, 0.9])
def test_the_lift_covers_new_exchangeable_units_at_the_level_with_its_confidence(level):
    """Monte Carlo with known truth: fit and calibrate on 30 units; in at least 95 % of such fleets (less two
    binomial standard errors) the lifted FOGM bound covers at least ``level`` of 2,000 new units of the same law."""
    rng = np.random.default_rng(7)
    nf, n, reps = 120, 30, 40
    f = np.linspace(0, 0.5 / DT, nf)
    S = FOGM(0.1, 4 * 3600.0).sampled_psd(f, DT)
    held = []
    for _ in range(reps):
        rows = _curves(rng, n, nf, S)
        cal = calibrate(rows, [str(i) for i in range(n)], _fogm_fit(f), f, split="station", coverage=level)
        model, bound = _fogm_fit(f)(rows.max(axis=0))
        lifted = bound * 10 ** (cal.applied_db / 10)
        new = _curves(rng, 2000, nf, S)
        held.append(
            np.mean((new <= lifted * (1 + 1e-12)).all(axis=1)) >= level - 2 * np.sqrt(level * (1 - level) / 2000)
        )
        assert cal.reached >= level and cal.method == "rank"
    assert np.mean(held) >= 0.95 - 2 * np.sqrt(0.95 * 0.05 / reps)


def test_a_shaped_lift_scores_over_its_shape_and_a_flat_shape_is_the_uniform_lift():
    """Exact values: with a fixed shape w, each score is the raw one over w where it is reached; w = 1 is uniform."""
    f = np.arange(4.0)
    rows = np.array([[1.0, 2.0, 1.0, 0.5], [1.0, 1.0, 3.0, 0.5], [0.5, 1.0, 1.0, 0.25], [1.0, 1.0, 1.0, 1.0]])
    identity = lambda e: (None, e)  # noqa: E731
    w = np.array([1.0, 0.5, 1.0, 0.25])
    cal = calibrate(rows, list("abcd"), identity, f, split="station", coverage=0.3, confidence=0.75, shape=lambda r: w)
    score = {u.unit: u.score_db for u in cal.units}
    db2, db3 = 10 * np.log10(2), 10 * np.log10(3)
    assert score["a"] == pytest.approx(db2 / 0.5) and score["b"] == pytest.approx(db3)  # a at f1, b at f2
    assert score["d"] == pytest.approx(db2 / 0.25)  # d at f3, where the shape is a quarter
    assert score["c"] == pytest.approx(-db2)  # c sets nothing: its largest (negative) excess over w, at f0
    assert cal.quantile_db == pytest.approx(db2 / 0.5) and np.allclose(cal.lift_db, db2 / 0.5 * w)  # 3rd of 4
    assert coverage_record(cal)["lift_shape"] == "spread" and "shaped by the units' spread" in cal.statement()
    flat = calibrate(
        rows, list("abcd"), identity, f, split="station", coverage=0.3, confidence=0.75, shape=lambda r: np.ones(4)
    )
    plain = calibrate(rows, list("abcd"), identity, f, split="station", coverage=0.3, confidence=0.75)
    assert [u.score_db for u in flat.units] == [u.score_db for u in plain.units] and plain.shape is None
    assert flat.applied_db == plain.applied_db == plain.lift_db


def test_the_spread_shape_follows_where_the_units_differ():
    """Units that agree above 1 Hz and differ by up to 10x below: w = 1 at the low end, the floor at the high."""
    rng = np.random.default_rng(5)
    f = np.geomspace(1e-3, 10, 40)
    drift = 10 ** rng.uniform(0, 1, size=(6, 1)) * (f < 1)[None, :]
    rows = 1e-6 * (1 + drift * (1e-2 / f) ** 2) * rng.uniform(0.98, 1.02, size=(6, 40))
    w = spread_shape(rows)
    assert w.max() == 1.0 and np.all(w >= 0.2) and w[0] > 0.8 and np.all(w[f > 2] == 0.2)
    assert spread_shape(rows[:1]) is None and spread_shape(np.ones((3, 40))) is None
    gappy = rows.copy()
    gappy[1:, -1] = -np.inf  # one unit has the last bin: it gets the whole lift
    assert spread_shape(gappy)[-1] == 1.0


@pytest.mark.slow
@pytest.mark.parametrize("level", [0.8, 0.9])
def test_the_shaped_lift_covers_new_units_at_the_level_requested_and_lifts_less_where_they_agree(level):
    """Monte Carlo with known truth: units share a white level and differ in a low-frequency drift (log-uniform
    over a decade) seen through chi-square(10) estimates. Fit (the envelope itself) and calibrate on 30 units
    with the spread shape, then count new units under the lifted bound: at least the level less two binomial
    standard errors; and the lift at the top frequencies is below the uniform lift of the same units."""
    rng = np.random.default_rng(11)
    n, reps = 30, 40
    f = np.geomspace(1e-3, 10, 40)
    identity = lambda e: (None, e)  # noqa: E731

    def units(k):
        drift = 10 ** rng.uniform(0, 1, size=(k, 1))
        return 1e-6 * (1 + drift * (1e-2 / f) ** 2) * rng.chisquare(10, size=(k, f.size)) / 10

    covered, saved = [], []
    for _ in range(reps):
        rows = units(n)
        cal = calibrate(
            rows, [str(i) for i in range(n)], identity, f, split="recording", coverage=level, shape=spread_shape
        )
        uniform = calibrate(rows, [str(i) for i in range(n)], identity, f, split="recording", coverage=level)
        lifted = rows.max(axis=0) * 10 ** (cal.lift_db / 10)
        covered += list((units(n) <= lifted * (1 + 1e-12)).all(axis=1))
        saved.append(uniform.applied_db - cal.lift_db[-1])
        assert cal.reached >= level
    se = np.sqrt(level * (1 - level) / len(covered))
    assert np.mean(covered) >= level - 2 * se
    assert np.median(saved) > 0


def test_station_years_are_the_units_when_the_record_spans_two_years():
    ho = xr.Dataset(
        {"held_out_envelope": (("station", "record_year", "constraint"), np.array([[[1.0, 2.0], [3.0, -np.inf]]] * 2))},
        coords={"station": ["A", "B"], "record_year": [0, 1], "constraint_frequency": ("constraint", [0.0, 1.0])},
    )
    split, labels, years, rows = unit_rows([ho], by_year=True)
    assert split == "station_year" and labels == ["A", "A", "B", "B"] and list(years) == [0, 1, 0, 1]
    np.testing.assert_array_equal(rows[1], [3.0, -np.inf])
    split, labels, years, rows = unit_rows([ho], by_year=False)
    assert split == "station" and labels == ["A", "B"] and list(years) == [-1, -1]
    np.testing.assert_array_equal(rows[0], [3.0, 2.0])


def test_fleet_coverage_reads_summaries_from_files(tmp_path):
    from tropobound.io.files import write_netcdf
    from tropobound.io.residuals import validate_residuals
    from tropobound.stages.coverage import fleet_coverage
    from tropobound.stages.spectra import SpectralParams, batch_spectra
    from tropobound.synthetic.fleet import generate_fleet

    ds, _ = generate_fleet(seed=7, n_stations=8, days=20)
    valid = validate_residuals(ds, "t", min_valid=10)
    spectra = batch_spectra(valid, SpectralParams(3 * 3600.0, 6 * 3600.0))
    files = []
    for k, part in enumerate((spectra[:3], spectra[3:])):
        files.append(tmp_path / f"{k}.summary.nc")
        write_netcdf(held_out_envelopes(part, valid["time"].values[0]), files[-1])
    with xr.open_dataset(files[0]) as sm:
        f = sm["constraint_frequency"].values
    cal = fleet_coverage(files, _fogm_fit(f), coverage=0.8)
    assert cal.split == "station" and sorted(u.unit for u in cal.units) == [str(s) for s in valid["station"].values]
    model, bound = _fogm_fit(f)(np.max([h for h in (u.held_out for u in cal.units) if h is not None], axis=0))
    for u in cal.units:  # a unit that sets nothing is scored against the fleet bound, <= 0 dB
        assert u.sets_envelope or u.score_db <= 1e-9


def test_each_recording_held_out_per_channel():
    """IMU units: the recordings, per channel, on the bins every recording has."""
    from tropobound.stages.coverage import recording_coverage

    rng = np.random.default_rng(3)
    f = np.geomspace(1e-3, 10, 40)
    specs = []
    for r in range(4):
        n = 40 - r  # a shorter record lacks the lowest bins
        up = rng.chisquare(4, size=(2, n)) / 4 * 1e-6
        specs.append(
            xr.Dataset(
                {"psd_upper": (("channel", "frequency"), up)},
                coords={"channel": ["gyro_x", "accel_x"], "frequency": f[40 - n :]},
                attrs={"recording": f"rec{r}"},
            )
        )
    cals = recording_coverage(specs, lambda e, ff, c: (None, e), coverage=0.8, confidence=0.55)
    assert list(cals) == ["gyro_x", "accel_x"]
    for c in cals.values():
        assert [u.unit for u in c.units] == [f"rec{r}" for r in range(4)] and c.split == "recording"
        assert all(u.frequency.size == 37 for u in c.units if u.sets_envelope)  # the common bins
        assert c.rank == 4 and c.reached == pytest.approx(0.45 ** (1 / 4))  # P(Binom(4, 0.8) <= 3) = 0.59


def test_uncalibrated_offers_the_papers_bound_and_states_what_it_supports():
    """``bound.coverage: null``: no lift even where units exceed the bound; the level the paper's bound supports."""
    f = np.arange(3.0)
    rows = np.array([[1.0, 2.0, 1.0], [2.0, 1.0, 1.0], [1.0, 1.0, 2.0], [0.5, 0.5, 0.5]])
    cal = calibrate(rows, list("abcd"), lambda e: (None, e), f, split="station", coverage=None, confidence=0.6)
    assert cal.method == "none" and cal.applied_db == 0.0 and cal.quantile_db > 0 and not cal.warning
    assert cal.reached == pytest.approx(stats.beta.ppf(0.4, 1, 4))  # only d lies under the bound fitted without it
