"""Exports: the bound in the form the user's filter reads, still a bound, each Kalman-checked (rules export_*).

- **Troposphere** (``results/{run}model/exports/``): the FOGM as ``(sigma, tau)`` and as discrete ``(phi, q)`` at
  the data's interval and ``export.dt_s``; the least random walk that bounds the model at every frequency (RTKLIB's
  ``stats-prntrop``, m/sqrt(s)); the white + random-walk pair of the frontier the worked example's filter predicts
  least with. Each form's price is that filter's predicted zenith sd after ``bound.filter.mission_s``; each form is
  checked by the worked example's filters designed with it, against the envelope and every segment
  (:func:`tropobound.stages.verify.verify_fleet`).
- **IMU** (``results/imu/exports/``): per sensor kind one white + random-walk pair that bounds every channel of the
  kind (kalibr's and VINS-Fusion's form), the least drift of the integrated error over ``export.imu_horizon_s``
  (:func:`tropobound.noise.pairs.tightest_pair`), and the frontier of pairs; each checked, beside the native
  model, by the strapdown example (:mod:`tropobound.noise.kalman.strapdown`) against the envelope and every
  recording.

The pairs come from :mod:`tropobound.noise.pairs` (a pair's PSD on or above the model's on all of ``(0, f_N]``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from tropobound import __version__
from tropobound.config_types import BoundFilterSection, ExportSection
from tropobound.noise.kalman.riccati import RATIO_TOLERANCE
from tropobound.noise.models import (
    FOGM,
    NoiseModel,
    RandomWalk,
    fogm_discrete,
    model_components,
    model_from_components,
    without_null_parts,
)
from tropobound.noise.pairs import Pair, dense_grid, dominance, pair_frontier, random_walk_only, tightest_pair
from tropobound.stages.fit import filter_mission_variances

__all__ = [
    "CONVENTION",
    "KALIBR_KEYS",
    "VINS_KEYS",
    "TroposphereForms",
    "troposphere_forms",
    "troposphere_check",
    "troposphere_record",
    "RTKLIB_MERGE",
    "rtklib_lines",
    "imu_pairs",
    "drift_sd",
    "imu_check",
    "imu_record",
    "kalibr_yaml",
    "vins_yaml",
    "recordings_of",
    "TroposphereExport",
    "export_troposphere",
    "ImuExport",
    "export_imu",
]

#: The units convention every export states.
CONVENTION = (
    "continuous time, two-sided PSDs: white noise of density n (PSD n^2) and a random walk K (the walk's PSD "
    "(K / (2 pi f))^2); at sample interval dt the white sequence has sd n / sqrt(dt) and the walk's increments sd "
    "K sqrt(dt) (kalibr's discretisation)"
)

#: kalibr's ``imu.yaml`` keys per sensor kind: (noise density, random walk); OpenVINS reads the same.
KALIBR_KEYS = {
    "accel": ("accelerometer_noise_density", "accelerometer_random_walk"),
    "gyro": ("gyroscope_noise_density", "gyroscope_random_walk"),
}

#: VINS-Fusion's keys per sensor kind.
VINS_KEYS = {"accel": ("acc_n", "acc_w"), "gyro": ("gyr_n", "gyr_w")}

#: Units of (density, random walk) per kind, SI.
PAIR_UNITS = {"accel": ("m/s^2/sqrt(Hz)", "m/s^3/sqrt(Hz)"), "gyro": ("rad/s/sqrt(Hz)", "rad/s^2/sqrt(Hz)")}


# -- troposphere


def _lowest_bin(env: xr.Dataset) -> float:
    f = env["frequency"].values
    return float(f[f > 0].min())


@dataclass(frozen=True)
class TroposphereForms:
    """The simpler forms of a fleet model that still bound it: the random walk, and the white + random-walk pair."""

    random_walk: RandomWalk
    pair: Pair

    def models(self) -> dict[str, NoiseModel]:
        """Return the forms as noise models, by their export names (``random_walk``, ``white_random_walk``)."""
        return {"random_walk": self.random_walk, "white_random_walk": self.pair.model}


def troposphere_forms(
    record: Mapping, env: xr.Dataset, flt: BoundFilterSection
) -> tuple[TroposphereForms, pd.DataFrame]:
    """Return the simpler forms of a fleet model that still bound it: ``random_walk`` and ``white_random_walk``.

    ``record`` is the model record (``model/fit.json``); the pairs bound its model at every frequency of
    ``(0, f_N]`` (:func:`tropobound.noise.pairs.dominance` on a grid from the envelope's lowest bin). The white +
    random-walk pair is the frontier's point of least predicted zenith variance of the worked example's filter
    (``bound.filter``); returns the forms and the frontier with each pair's ``predicted_sd_m``.
    """
    dt = float(record["sample_interval_s"])
    model = model_from_components(record["components"])
    dom = [dominance(model, dense_grid(_lowest_bin(env), dt), dt)]
    frontier = pair_frontier(dom)
    pairs = [Pair(float(n), float(k)) for n, k in zip(frontier["density"], frontier["random_walk"])]
    var = filter_mission_variances([p.model for p in pairs], dt, flt)
    frontier["predicted_sd_m"] = np.sqrt(var)
    best = pairs[int(np.argmin(var))]
    return TroposphereForms(RandomWalk(random_walk_only(dom).random_walk), best), frontier


def _predicted_sd(model: NoiseModel, dt: float, flt: BoundFilterSection) -> float:
    return float(np.sqrt(filter_mission_variances([model], dt, flt)[0]))


#: Stations a tropospheric export check holds in memory at a time (rule ``verify_batch``'s order of size).
CHECK_STATIONS = 256


def _segment_rows(
    residuals: xr.Dataset, segments: pd.DataFrame, designs: Mapping[str, list], bias_m, threads, scheduler
) -> dict[str, list[pd.DataFrame]]:
    """Each design's segment checks, :data:`CHECK_STATIONS` stations read at a time, each chunk once for all."""
    from tropobound.stages.verify import segment_checks

    rows: dict[str, list[pd.DataFrame]] = {k: [] for k in designs}
    names = residuals["station"].values.astype(str)
    for a in range(0, names.size, CHECK_STATIONS):
        batch = residuals.isel(station=slice(a, a + CHECK_STATIONS)).load()
        segs = segments[segments["station"].astype(str).isin(names[a : a + CHECK_STATIONS])]
        for k, d in designs.items():
            rows[k].append(segment_checks(batch, segs, d, threads, None, scheduler, bias_m))
    return rows


def troposphere_check(
    residuals: xr.Dataset,
    segments: pd.DataFrame,
    env: xr.Dataset,
    forms: Mapping[str, NoiseModel],
    dt: float,
    threads: int = 1,
    scheduler: str | None = None,
) -> tuple[dict[str, dict], pd.DataFrame]:
    """Return each form's Kalman check: the worked example's filters designed with it.

    Against the envelope and every non-fault segment: the steps of rules ``verify_batch`` and ``verify``
    (:func:`tropobound.stages.verify.verify_fleet`'s), with ``residuals`` (m, lazily opened) read a chunk of
    stations at a time, once for every form, and forms of one PSD (a white part of no power is none) checked once.
    Per form: worst ratio and where, ``holds`` and the tropospheric part's worst; and the table of each form's
    worst ratio per filter and output.
    """
    from tropobound.stages.verify import design_filters, fleet_bias, reduce_checks

    key = {name: json.dumps(model_components(without_null_parts(m))) for name, m in forms.items()}
    models = {key[name]: without_null_parts(m) for name, m in forms.items()}
    designs = {k: design_filters(m, dt) for k, m in models.items()}
    bias = fleet_bias(segments)
    rows = _segment_rows(
        residuals, segments, designs, None if bias is None else bias["segment_mean_m"], threads, scheduler
    )
    n = int(segments["in_envelope"].sum())
    checked = {k: reduce_checks(env, models[k], dt, designs[k], rows[k], n, bias) for k in models}
    out, tables = {}, []
    fields = ("worst_ratio", "where", "holds", "ratio_tolerance", "worst_tropo_ratio", "worst_tropo_where")
    for name in forms:
        summary, rec = checked[key[name]]
        out[name] = {f: rec[f] for f in fields}
        worst = summary.groupby(["filter", "output"], as_index=False)[["ratio", "tropo_ratio"]].max()
        tables.append(worst.assign(form=name))
    return out, pd.concat(tables, ignore_index=True)[["form", "filter", "output", "ratio", "tropo_ratio"]]


def troposphere_record(
    record: Mapping,
    forms: TroposphereForms,
    checks: Mapping[str, dict],
    flt: BoundFilterSection,
    export: ExportSection,
) -> dict:
    """Return ``model/exports/troposphere.json``: the FOGM in continuous and discrete form, the forms, their price."""
    dt = float(record["sample_interval_s"])
    model = model_from_components(record["components"])
    intervals = sorted({dt, *export.dt_s})
    fogm = next((c for c in model.components if isinstance(c, FOGM)), None) if hasattr(model, "components") else model
    discrete = []
    if isinstance(fogm, FOGM):
        discrete = [
            dict(zip(("dt_s", "phi", "q_m2"), (s, *map(float, fogm_discrete(fogm.sigma, fogm.tau, s)))))
            for s in intervals
        ]
    rw, pair = forms.random_walk, forms.pair
    rows = {
        "model": {
            "components": record["components"],
            "predicted_sd_m": _predicted_sd(model, dt, flt),
            "kalman_check": None,  # the model's own: verify/verify.json
        },
        "random_walk": {
            "K_m_per_sqrt_s": float(rw.K),
            "q_m2_per_s": float(rw.K**2),
            "rtklib": f"stats-prntrop ={rw.K:.6e}",
            "predicted_sd_m": _predicted_sd(rw, dt, flt),
            "kalman_check": checks["random_walk"],
        },
        "white_random_walk": {
            "white_density_m_per_sqrt_hz": float(pair.density),
            "white_var_m2_per_sample": float(pair.discrete(dt)["white_sd"] ** 2),
            "K_m_per_sqrt_s": float(pair.random_walk),
            "predicted_sd_m": _predicted_sd(pair.model, dt, flt),
            "kalman_check": checks["white_random_walk"],
        },
    }
    return {
        "convention": CONVENTION,
        "sample_interval_s": dt,
        "fogm": {"sigma_m": float(record["sigma_m"]), "tau_s": float(record["tau_s"]), "discrete": discrete},
        "forms": rows,
        "price": "predicted zenith tropospheric sd of the worked example's filter (bound.filter) after "
        f"{flt.mission_s:g} s, m: the model {rows['model']['predicted_sd_m']:.4g}, the random walk "
        f"{rows['random_walk']['predicted_sd_m']:.4g}, "
        f"white + random walk {rows['white_random_walk']['predicted_sd_m']:.4g}",
        "holds": all(c["holds"] for c in checks.values()),
        "tropobound_version": __version__,
    }


#: How a user merges the fragment with their own RTKLIB options (a later line of an option file wins).
RTKLIB_MERGE = "cat your.conf rtklib.conf > merged.conf && rnx2rtkp -k merged.conf -o SITE.pos OBS NAV"


def rtklib_lines(export: Mapping) -> str:
    """Return ``rtklib.conf``: an RTKLIB option file fragment carrying the random-walk export.

    It sets the zenith delay estimated (``pos1-tropopt``, which the process noise needs) and its process noise
    (``stats-prntrop``); merged after the user's own options (:data:`RTKLIB_MERGE`: RTKLIB takes an option's last
    line), for ``rnx2rtkp -k`` or RTKNAVI's "Load" options.
    """
    rw = export["forms"]["random_walk"]
    check = rw["kalman_check"]
    return (
        "# tropobound: an RTKLIB option file fragment (RTKLIB 2.4.3 keys); merge it after your options:\n"
        f"#   {RTKLIB_MERGE}\n"
        "# the least random walk whose PSD lies on or above the fleet's bound at every frequency\n"
        f"# (Kalman-checked: worst actual/predicted {check['worst_ratio']:.6g}, "
        f"{'holds' if check['holds'] else 'BROKEN'}); m/sqrt(s): RTKLIB adds K^2 |dt| to the zenith delay's variance\n"
        "# at each epoch (and (0.1 K)^2 |dt| to the gradients' with est-ztdgrad, which you may set instead)\n"
        "pos1-tropopt       =est-ztd  # (off,saas,sbas,est-ztd,est-ztdgrad) the zenith delay estimated\n"
        "stats-prntrop      =" + f"{rw['K_m_per_sqrt_s']:.6e}" + "  # (m/sqrt(s)) zenith tropospheric delay\n"
    )


# -- IMU


def drift_sd(density, random_walk, horizon_s: float):
    """Return the sd of a pair's integrated error after ``horizon_s`` of free inertial navigation.

    ``sqrt(n**2 T + K**2 T**3 / 3)`` for white noise of ``density`` n and a random walk ``random_walk`` K (attitude
    or velocity units); arrays are taken element by element.
    """
    return np.sqrt(density**2 * horizon_s + random_walk**2 * horizon_s**3 / 3)


def imu_pairs(record: Mapping, env: xr.Dataset, horizon_s: float) -> dict[str, tuple[Pair, pd.DataFrame]]:
    """Return per sensor kind the pair that bounds every channel of the kind, and the frontier.

    The pair of least drift of the integrated error (attitude, velocity) over ``horizon_s`` of free inertial
    navigation, ``n**2 T + K**2 T**3 / 3``, among those whose PSD lies on or above every channel's bound (white +
    FOGM + random walk + lines, ``imu/model.json``) on all of ``(0, f_N]``. The frontier has each pair's
    ``drift_sd`` at the horizon.
    """
    from tropobound.stages.imu import composite_model

    dt = float(record["sample_interval_s"])
    f_low = _lowest_bin(env)
    out = {}
    for kind in sorted({e["kind"] for e in record["channels"].values()}):
        doms = [
            dominance(composite_model(e), dense_grid(f_low, dt, [x["f0_hz"] for x in e.get("lines", [])]), dt)
            for e in record["channels"].values()
            if e["kind"] == kind
        ]
        pair = tightest_pair(doms, horizon_s, horizon_s**3 / 3.0)  # the drift variance's weights on n**2, K**2
        frontier = pair_frontier(doms)
        frontier.insert(0, "kind", kind)
        frontier["drift_sd"] = drift_sd(frontier["density"], frontier["random_walk"], horizon_s)
        out[kind] = (pair, frontier)
    return out


def imu_check(
    record: Mapping,
    env: xr.Dataset,
    pairs: Mapping[str, tuple[Pair, pd.DataFrame]],
    recordings: Mapping[str, xr.Dataset],
    fix_s: float,
) -> pd.DataFrame:
    """Return the strapdown example's check per channel, design (``native``, ``export``) and source.

    Each channel's filter (:func:`tropobound.noise.kalman.strapdown_example`, aided every sample by a fix of sd
    ``sqrt(white level x fix_s)``) designed with the channel's bound and with its kind's pair; the actual variance
    for the envelope as the error's PSD (through the same quadrature as the design's model, so that a PSD under
    the model gives a ratio under 1) and for every recording's demeaned series. Columns ``channel``, ``design``,
    ``source``, ``predicted``, ``actual``, ``ratio``.
    """
    from tropobound.noise.kalman import strapdown_example
    from tropobound.stages.imu import composite_model

    dt = float(record["sample_interval_s"])
    f = env["frequency"].values
    pos = f > 0
    rows = []
    for c, e in record["channels"].items():
        native = composite_model(e)
        fix_sd = float(np.sqrt(e["white_level"] * fix_s))
        for design, model in (("native", native), ("export", pairs[e["kind"]][0].model)):
            ex = strapdown_example(model, dt, fix_sd)
            quad = ex.actual_from_psd(f[pos], model.sampled_psd(f[pos], dt))
            env_actual = ex.actual_from_psd(f[pos], env["envelope"].sel(channel=c).values[pos])
            rows.append((c, design, "envelope", quad, env_actual))
            for name, rec in recordings.items():
                rows.append((c, design, name, ex.predicted, ex.actual_from_series(rec["signal"].sel(channel=c).values)))
    out = pd.DataFrame(rows, columns=["channel", "design", "source", "predicted", "actual"])
    out["ratio"] = out["actual"] / out["predicted"]
    return out


def _check_summary(table: pd.DataFrame, design: str) -> dict:
    t = table[table["design"] == design]
    w = t.loc[t["ratio"].idxmax()]
    return {
        "worst_ratio": float(w["ratio"]),
        "where": f"{w['channel']}, {w['source']}",
        "holds": bool(w["ratio"] <= 1.0 + RATIO_TOLERANCE),
        "ratio_tolerance": RATIO_TOLERANCE,
        "n_checks": len(t),
    }


def imu_record(
    record: Mapping, pairs: Mapping[str, tuple[Pair, pd.DataFrame]], checks: pd.DataFrame, export: ExportSection
) -> dict:
    """Return ``imu/exports/imu_noise.json``: per kind the pair with its units and discrete form.

    Per channel the native model's white density and walk beside it; the strapdown check of both.
    """
    dt = float(record["sample_interval_s"])
    T = export.imu_horizon_s
    kinds = {}
    for kind, (pair, _) in pairs.items():
        units = PAIR_UNITS.get(kind, ("u/sqrt(Hz)", "u/s/sqrt(Hz)"))
        kinds[kind] = {
            "noise_density": pair.density,
            "random_walk": pair.random_walk,
            "units": {"noise_density": units[0], "random_walk": units[1]},
            "discrete": pair.discrete(dt),
            "drift_sd_at_horizon": float(drift_sd(pair.density, pair.random_walk, T)),
            "channels": sorted(c for c, e in record["channels"].items() if e["kind"] == kind),
        }
    channels = {
        c: {
            "kind": e["kind"],
            "native_white_density": float(np.sqrt(e["white_level"])),
            "native_random_walk": float(e["K"]),
        }
        for c, e in record["channels"].items()
    }
    export_check = _check_summary(checks, "export")
    return {
        "convention": CONVENTION,
        "criterion": f"least drift of the integrated error (attitude, velocity) over export.imu_horizon_s = {T:g} s "
        "of free inertial navigation, n^2 T + K^2 T^3 / 3, among the pairs whose PSD lies on or above every channel's "
        "bound of the kind at every frequency",
        "horizon_s": T,
        "update_rate_hz": 1.0 / dt,
        "sample_interval_s": dt,
        "kinds": kinds,
        "channels": channels,
        "kalman_check": {
            "filter": "per channel: theta[k+1] = theta[k] + dt e[k], aided every sample by a fix of theta of sd "
            f"sqrt(white level x {export.imu_fix_s:g} s); steady state",
            "export": export_check,
            "native": _check_summary(checks, "native"),
        },
        "holds": export_check["holds"],
        "tropobound_version": __version__,
    }


def _header(export: Mapping, tool: str) -> list[str]:
    check = export["kalman_check"]["export"]
    return [
        f"# tropobound {export['tropobound_version']}: IMU noise for {tool}, a bound of the recordings' PSD",
        "# (white + FOGM + random walk + lines, Eq. 26) by one white + random-walk pair per sensor kind.",
        f"# Convention: {CONVENTION}.",
        f"# Criterion: {export['criterion']}.",
        f"# Kalman check (strapdown example, every channel, envelope and every recording): worst actual/predicted "
        f"{check['worst_ratio']:.6g} at {check['where']}: {'holds' if check['holds'] else 'BROKEN'}.",
    ]


def kalibr_yaml(export: Mapping) -> str:
    """Return kalibr's ``imu.yaml`` (OpenVINS's ``kalibr_imu_chain.yaml`` takes the same keys under ``imu0``)."""
    lines = _header(export, "kalibr / OpenVINS")
    for kind, label in (("accel", "#Accelerometers"), ("gyro", "#Gyroscopes")):
        if kind not in export["kinds"]:
            lines.append(f"# no {label[1:].lower()} in the recordings")
            continue
        k, (kd, kw) = export["kinds"][kind], KALIBR_KEYS[kind]
        lines += [
            label,
            f"{kd}: {k['noise_density']:.6e}  # [{k['units']['noise_density']}] noise density (continuous-time)",
            f"{kw}: {k['random_walk']:.6e}  # [{k['units']['random_walk']}] bias random walk",
        ]
    lines += ["rostopic: /imu0", f"update_rate: {export['update_rate_hz']:.6g}  # Hz (for the discretisation above)"]
    return "\n".join(lines) + "\n"


def vins_yaml(export: Mapping) -> str:
    """Return VINS-Fusion's IMU keys, to paste into its configuration (which keeps its ``%YAML:1.0`` header)."""
    lines = _header(export, "VINS-Fusion")
    for kind in ("accel", "gyro"):
        if kind in export["kinds"]:
            k, (kn, kw) = export["kinds"][kind], VINS_KEYS[kind]
            lines += [
                f"{kn}: {k['noise_density']:.6e}  # [{k['units']['noise_density']}] measurement noise density",
                f"{kw}: {k['random_walk']:.6e}  # [{k['units']['random_walk']}] bias random walk",
            ]
    return "\n".join(lines) + "\n"


def recordings_of(paths: Sequence[str], imu) -> dict[str, xr.Dataset]:
    """Read the recordings a model was fitted on (``imu`` the typed ``imu`` settings), by name."""
    from tropobound.io.imu import recording_name
    from tropobound.stages.imu import read_recording

    return {recording_name(p): read_recording(p, imu) for p in paths}


# -- the entry points of the rules and of tropobound.export


@dataclass(frozen=True)
class TroposphereExport:
    """What :func:`export_troposphere` returns: the record, RTKLIB's lines, the frontier and the checks' table."""

    record: dict
    rtklib: str
    frontier: pd.DataFrame
    checks: pd.DataFrame

    def write(self, folder: str | os.PathLike) -> None:
        """Write ``troposphere.json`` (validated), ``rtklib.conf``, ``frontier.csv`` and ``kalman_check.csv``."""
        from tropobound.records import TroposphereExportRecord

        _write(folder, {"troposphere.json": (self.record, TroposphereExportRecord), "rtklib.conf": self.rtklib},
               {"frontier.csv": self.frontier, "kalman_check.csv": self.checks})  # fmt: skip


def _write(folder: str | os.PathLike, texts: Mapping, tables: Mapping[str, pd.DataFrame]) -> None:
    """Write an export's files: records as validated JSON, texts as they are, tables as CSV."""
    from tropobound.io.files import write_text
    from tropobound.records import checked

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    for name, value in texts.items():
        text = json.dumps(checked(value[0], value[1]), indent=2) if isinstance(value, tuple) else value
        write_text(text, out / name)
    for name, table in tables.items():
        table.to_csv(out / name, index=False)


def export_troposphere(
    model: Mapping,
    env: xr.Dataset,
    segments: pd.DataFrame,
    residuals: xr.Dataset,
    flt: BoundFilterSection,
    export: ExportSection,
    threads: int = 1,
    scheduler: str | None = None,
) -> TroposphereExport:
    """Derive, price and check a fleet model's simpler forms (rule ``export_model``).

    ``model`` is the model record (``model/fit.json``: the exports are checked beside the model's own check, rule
    ``verify``), ``residuals`` the validated residuals (m) the segments (``segments.csv``) index.
    """
    dt = float(model["sample_interval_s"])
    forms, frontier = troposphere_forms(model, env, flt)
    checks, table = troposphere_check(residuals, segments, env, forms.models(), dt, threads, scheduler)
    record = troposphere_record(model, forms, checks, flt, export)
    return TroposphereExport(record, rtklib_lines(record), frontier, table)


@dataclass(frozen=True)
class ImuExport:
    """What :func:`export_imu` returns: the record, kalibr's and VINS-Fusion's files, the frontier, the checks."""

    record: dict
    kalibr: str
    vins: str
    frontier: pd.DataFrame
    checks: pd.DataFrame

    def write(self, folder: str | os.PathLike) -> None:
        """Write ``imu_noise.json`` (validated), ``kalibr.yaml``, ``vins_fusion.yaml``, the frontier and the checks."""
        from tropobound.records import ImuExportRecord

        texts = {
            "imu_noise.json": (self.record, ImuExportRecord),
            "kalibr.yaml": self.kalibr,
            "vins_fusion.yaml": self.vins,
        }
        _write(folder, texts, {"frontier.csv": self.frontier, "kalman_check.csv": self.checks})


def export_imu(
    model: Mapping, env: xr.Dataset, recordings: Mapping[str, xr.Dataset], export: ExportSection
) -> ImuExport:
    """Derive and check the IMU model's per-kind pairs (rule ``export_imu``).

    ``model`` is ``imu/model.json``, ``env`` ``imu/envelope.nc``, ``recordings`` the recordings it was fitted on
    (SI units, :func:`recordings_of`).
    """
    pairs = imu_pairs(model, env, export.imu_horizon_s)
    checks = imu_check(model, env, pairs, recordings, export.imu_fix_s)
    record = imu_record(model, pairs, checks, export)
    frontier = pd.concat([f for _, f in pairs.values()], ignore_index=True)
    return ImuExport(record, kalibr_yaml(record), vins_yaml(record), frontier, checks)
