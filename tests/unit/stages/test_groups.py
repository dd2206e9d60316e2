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
    ds = two_populations(seed=1)
    summary = summary_of(ds)
    settings = group_settings({"by": "column", "column": "region"})
    members = station_groups(station_coordinates(ds), settings, "fleet.nc")
    fit = offered_bound_fit(summary, DT, BOUND)
    units = group_units([summary], settings, {s: "all" for s in members}, False)
    constraints = (summary["constraint_frequency"].values, summary["constraint_grid"].values.astype(str))
    glob = fit_group("all", units["all"], constraints, fit, coverage=LEVEL, margin_db=0.0, dt=DT, fallback={})
    rows = fleet_groups(
        [summary], settings, members, fit, global_model=glob, coverage=LEVEL, margin_db=0.0, by_year=False, dt=DT
    )
    return rows, glob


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
        assert "cannot be supported with 0.95 confidence by 6 units" in r["warning"] and "global bound" in r["warning"]
        assert r["coverage_reached"] == glob["coverage_reached"]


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
