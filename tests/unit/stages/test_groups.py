"""Bounds per group (stages.groups): a dry and a wet population, latitude bands, climates and seasons."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from tropobound.config_types import section
from tropobound.errors import ConfigError, InputError
from tropobound.noise.models import model_from_components
from tropobound.stages.coverage import held_out_envelopes, offered_bound_fit
from tropobound.stages.groups import (
    DEFAULT_SEASONS,
    climate_class,
    fit_group,
    fleet_groups,
    group_settings,
    group_units,
    latitude_band,
    season_pieces,
    station_coordinates,
    station_groups,
)
from tropobound.stages.spectra import SpectralParams, batch_spectra
from tropobound.synthetic.fleet import generate_fleet

DT = 300.0
PARAMS = SpectralParams(T1=6 * 3600.0, T2=12 * 3600.0)
BOUND = section(
    "bound",
    {"model": "fogm", "tau_criterion": "min_sigma", "tau_s": None, "tau_grid": {"min_s": 600, "max_s": 1e6, "n": 60}},
)
LEVEL = 0.9  # 40 stations support it with 0.95 confidence (29 do), 6 do not
POPULATIONS = {
    "dry": {"sigma_range_m": (0.008, 0.015), "tau_range_s": (1800.0, 3600.0)},
    "wet": {"sigma_range_m": (0.04, 0.07), "tau_range_s": (3 * 3600.0, 8 * 3600.0)},
}


def two_populations(seed: int, n: int = 40, days: float = 20) -> xr.Dataset:
    """``n`` dry and ``n`` wet stations with a ``region`` coordinate (one draw; seeds give new stations)."""
    parts = []
    for k, (region, ranges) in enumerate(POPULATIONS.items()):
        ds, _ = generate_fleet(
            seed=seed + k,
            n_stations=n,
            days=days,
            white_range_m=(0.0, 0.002),
            seasonal_fraction=0.0,
            outage_fraction=0.0,
            storm_station=None,
            **ranges,
        )
        names = [f"{region[0].upper()}{i:03d}" for i in range(n)]
        parts.append(ds.assign_coords(station=names, region=("station", [region] * n)))
    out = xr.concat(parts, dim="station")
    out.attrs["sample_interval_s"] = DT
    return out


def summary_of(ds: xr.Dataset) -> xr.Dataset:
    """What a PSD batch's summary holds for the calibration (one batch)."""
    spectra = batch_spectra(ds, PARAMS, threads=2)
    return held_out_envelopes(spectra, ds["time"].values[0])


@pytest.fixture(scope="module")
def fitted():
    return _groups(two_populations(seed=1), LEVEL)


def test_the_dry_group_gets_a_bound_well_below_the_global_one(fitted):
    rows, glob = fitted
    by = {r["name"]: r for r in rows}
    assert set(by) == {"global", "dry", "wet"}
    assert by["global"]["sigma_m"] == glob["sigma_m"]
    assert by["dry"]["sigma_m"] <= 0.6 * glob["sigma_m"]
    # the wet stations set the global bound; their 40 need their largest score for 0.9 at 0.95 (the 80 the 78th)
    assert glob["sigma_m"] * 0.95 <= by["wet"]["sigma_m"] <= glob["sigma_m"] * 1.5
    for g in ("dry", "wet"):
        r = by[g]
        assert not r["fallback"] and r["n_units"] == 40 and len(r["stations"]) == 40
        assert r["coverage_requested"] == LEVEL and r["coverage_reached"] >= LEVEL
        assert r["kalman_holds"] and r["worst_tropo_ratio"] <= 1.0


def test_each_group_covers_its_own_new_stations_at_the_stated_level(fitted):
    """A second draw of each population: the share of its new stations under their group's bound at every
    constraint frequency is at least the level requested (two binomial standard errors)."""
    rows, _ = fitted
    new = two_populations(seed=101)
    summary = summary_of(new)
    f = summary["constraint_frequency"].values
    eq13 = summary["constraint_grid"].values.astype(str) == "eq13"
    env = summary["held_out_envelope"].max("record_year").values
    for r in rows[1:]:
        bound = model_from_components(r["components"]).sampled_psd(f, DT)
        mine = new["region"].values == r["name"]
        covered = np.all(env[mine][:, eq13] <= bound[eq13] * (1 + 1e-12), axis=1)
        se = np.sqrt(LEVEL * (1 - LEVEL) / mine.sum())
        assert covered.mean() >= LEVEL - 2 * se, (r["name"], covered.mean())


def test_a_group_too_small_for_the_level_says_so_and_takes_the_global_bound(fitted):
    _, glob = fitted
    ds = two_populations(seed=7, n=6)
    summary = summary_of(ds)
    settings = group_settings({"by": "column", "column": "region"})
    members = station_groups(station_coordinates(ds), settings, "fleet.nc")
    rows = fleet_groups(
        [summary],
        settings,
        members,
        offered_bound_fit(summary, DT, BOUND),
        global_model=glob,
        coverage=LEVEL,
        margin_db=0.0,
        by_year=False,
        dt=DT,
    )
    for r in rows[1:]:
        assert r["fallback"] and r["sigma_m"] == glob["sigma_m"] and r["tau_s"] == glob["tau_s"]
        assert "cannot be supported" in r["warning"] and "by 12 units" in r["warning"]  # the pool of 2 x 6
        assert "global bound" in r["warning"] and r["calibration"] == "pooled"
        assert r["coverage_reached"] == glob["coverage_reached"]


def _groups(ds: xr.Dataset, level: float, **settings) -> tuple[list[dict], dict]:
    """Group rows of ``ds`` by its region column at ``level`` (0.95 confidence), and the global fit's row."""
    summary = summary_of(ds)
    fit = offered_bound_fit(summary, DT, BOUND)
    groups = group_settings({"by": "column", "column": "region", **settings})
    members = station_groups(station_coordinates(ds), groups, "fleet.nc")
    units = group_units([summary], groups, {s: "all" for s in members}, False)
    constraints = (summary["constraint_frequency"].values, summary["constraint_grid"].values.astype(str))
    glob = fit_group("all", units["all"], constraints, fit, coverage=level, margin_db=0.0, dt=DT, fallback={})
    rows = fleet_groups(
        [summary], groups, members, fit, global_model=glob, coverage=level, margin_db=0.0, by_year=False, dt=DT
    )
    return rows, glob


def test_groups_of_40_get_their_own_bound_at_95_95_from_the_pooled_scores():
    """Two climates of 40 stations: alone, 40 units cannot support 0.95 with 0.95 confidence (59 can), and each
    group would fall back; pooled (the default), each gets its own bound stated at 0.95 with 0.95 confidence,
    the dry one at most 0.6 times the global sigma, and it covers its own new stations at that level."""
    ds = two_populations(seed=1)
    rows, glob = _groups(ds, 0.95)
    by = {r["name"]: r for r in rows}
    for g in ("dry", "wet"):
        r = by[g]
        assert not r["fallback"] and r["calibration"] == "pooled" and r["calibration_units"] == 80
        assert r["coverage_reached"] >= 0.95 and r["pool_p_value"] >= 0.05 and r["kalman_holds"]
    assert by["dry"]["sigma_m"] <= 0.6 * glob["sigma_m"]
    alone, _ = _groups(ds, 0.95, pooled=False)
    assert all(r["fallback"] and "needs at least 59" in r["warning"] for r in alone[1:])
    new = summary_of(two_populations(seed=101))
    f, eq13 = new["constraint_frequency"].values, new["constraint_grid"].values.astype(str) == "eq13"
    env = new["held_out_envelope"].max("record_year").values
    region = np.array([s[0] for s in new["station"].values.astype(str)])
    for g in ("dry", "wet"):
        bound = model_from_components(by[g]["components"]).sampled_psd(f, DT)
        mine = region == g[0].upper()
        assert np.mean(np.all(env[mine][:, eq13] <= bound[eq13], axis=1)) >= 0.95 - 2 * np.sqrt(0.95 * 0.05 / 40)


def test_a_group_whose_scores_do_not_fit_the_pool_is_named_and_takes_the_global_bound():
    """A third group whose stations spread over a decade of sigma: its scores about their mean are far wider
    than the others', so it is left out of the pool (Kolmogorov-Smirnov) and offered the global bound, named."""
    wide, _ = generate_fleet(
        seed=9,
        n_stations=40,
        days=20,
        sigma_range_m=(0.005, 0.08),
        tau_range_s=(1800.0, 8 * 3600.0),
        white_range_m=(0.0, 0.002),
        seasonal_fraction=0.0,
        outage_fraction=0.0,
        storm_station=None,
    )
    wide = wide.assign_coords(station=[f"X{i:03d}" for i in range(40)], region=("station", ["wide"] * 40))
    ds = xr.concat([two_populations(seed=1), wide], dim="station")
    rows, glob = _groups(ds, 0.95)
    by = {r["name"]: r for r in rows}
    assert by["wide"]["fallback"] and by["wide"]["pool_p_value"] < 0.05
    assert "(wide): its held-out scores about their mean differ" in by["wide"]["warning"]
    assert by["wide"]["sigma_m"] == glob["sigma_m"]
    assert not by["dry"]["fallback"] and by["dry"]["calibration_units"] == 80  # the pool of the two that fit


def test_latitude_bands_hold_their_lower_edge_and_the_last_its_upper():
    edges = [-90, -30, 30, 90]
    assert latitude_band(-30.0, edges) == "-30..30 deg"
    assert latitude_band(29.99, edges) == "-30..30 deg"
    assert latitude_band(90.0, edges) == "30..90 deg"
    assert latitude_band(-90.0, edges) == "-90..-30 deg"
    assert latitude_band(10.0, [20, 40]) is None
    coords = pd.DataFrame({"station": ["A", "B"], "lat": [10.0, 50.0], "lon": [0.0, 0.0]})
    with pytest.raises(InputError, match="f.nc.*station A: latitude 10.0 lies outside"):
        station_groups(coords, group_settings({"by": "latitude", "edges": [20, 40, 60]}), "f.nc")


def test_climate_classes_from_the_koeppen_geiger_map():
    assert climate_class(32.2, -110.9) == "B (arid)"  # Tucson, Arizona (BSh)
    assert climate_class(1.35, 103.8) == "A (tropical)"  # Singapore (Af)
    assert climate_class(51.5, -0.1) == "C (temperate)"  # London (Cfb)
    assert climate_class(-38.8, 188.2) == climate_class(-38.8, -171.8) == "Ocean"  # longitude taken modulo 360


def test_a_missing_column_names_the_file_and_what_it_has():
    coords = pd.DataFrame({"station": ["A"], "lat": [0.0], "lon": [0.0]})
    with pytest.raises(InputError, match="fleet.nc.*'region' is not a station coordinate.*lat, lon"):
        station_groups(coords, group_settings({"by": "column", "column": "region"}), "fleet.nc")


def test_season_pieces_cut_at_the_season_boundaries_and_drop_short_ones():
    """A 120-day WSS record from 1 January: DJF (59 days), MAM (61 days); a minimum of 60 days drops DJF."""
    ds, _ = generate_fleet(seed=2, n_stations=1, days=120, storm_station=None, outage_fraction=0.0)
    ds.attrs["sample_interval_s"] = DT
    spectra = batch_spectra(ds, PARAMS)[0]
    time = ds["time"].values
    valid = np.isfinite(ds["residual"].values[0])
    pieces, labels, excluded = season_pieces(spectra, time, valid, DEFAULT_SEASONS, lambda tau: 10 * 86400 / DT)
    assert labels == ["DJF", "MAM"] and excluded == 0
    assert pd.Timestamp(time[pieces[1].start]) == pd.Timestamp("2018-03-01")
    assert pieces[0].stop == pieces[1].start and pieces[1].stop == time.size
    pieces, labels, excluded = season_pieces(spectra, time, valid, DEFAULT_SEASONS, lambda tau: 59 * 86400 / DT)
    assert labels == ["MAM"] and excluded == 1  # DJF: 58.1 days of valid samples, MAM 60.1
    gappy = valid.copy()
    gappy[time >= np.datetime64("2018-03-01")] = False  # MAM has no data: too few valid samples, excluded
    pieces, labels, excluded = season_pieces(spectra, time, gappy, DEFAULT_SEASONS, lambda tau: 10 * 86400 / DT)
    assert labels == ["DJF"] and excluded == 1


def test_group_settings_are_checked_before_any_job():
    from tropobound.config import _check_groups

    with pytest.raises(ConfigError, match="edges must increase"):
        _check_groups({"by": "latitude", "edges": [0, -30, 30]})
    with pytest.raises(ConfigError, match="needs column"):
        _check_groups({"by": "column"})
    with pytest.raises(ConfigError, match="a month is in two seasons"):
        _check_groups({"by": "season", "seasons": {"wet": [6, 7, 8, 9], "dry": [9, 10]}})
    assert group_settings(None) is None and group_settings({"by": "season"}).seasons == DEFAULT_SEASONS


def test_a_group_name_from_the_file_is_text_on_the_map():
    """A column value is the user's data: on the plotly map it is escaped (no tag, no %{...} template)."""
    from tropobound.report.html import group_map

    positions = pd.DataFrame({"station": ["A", "B"], "lat": [1.0, 2.0], "lon": [3.0, 4.0]})
    hostile = '<a href="javascript:alert(1)">x</a> %{y}'
    fig = group_map(positions, [{"name": "global"}, {"name": hostile, "stations": ["A", "B"]}], "t")
    trace = fig.data[0]
    assert "<a" not in trace.name and "%{y}" not in trace.name and "&lt;a href" in trace.name
    assert "<a" not in trace.hovertemplate and trace.hovertemplate.count("%{") == 3
