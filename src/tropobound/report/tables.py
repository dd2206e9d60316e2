"""The report's tables, as pandas DataFrames."""

from __future__ import annotations

import re

import pandas as pd

from tropobound.report.load import RunOutputs, RunSummary
from tropobound.stages.summaries import station_margins_of

#: The bound models' names in the reports (``bound.model`` -> words).
BOUND_NAMES = {"fogm": "FOGM", "fogm_white": "FOGM + white", "fogm_white_rw": "white + FOGM + random walk"}

__all__ = [
    "station_margins",
    "model_table",
    "classification_table",
    "faults_table",
    "verify_table",
    "comparison_table",
    "exports_table",
    "held_out_table",
    "coverage_statement",
    "conservatism_table",
    "price_table",
    "criteria_table",
    "BOUND_NAMES",
    "DATASHEET_TERMS",
    "imu_lines_table",
    "imu_channel_table",
    "imu_datasheet_table",
    "imu_summary_table",
    "imu_tables",
    "ranked_title",
    "unranked_title",
    "groups_table",
    "HEADERS",
    "human_headers",
]


def station_margins(run: RunOutputs) -> pd.DataFrame:
    """Per station: the smallest margin (dB) of the bound over its non-fault segment PSDs, closest first.

    The run's per-batch summaries when it has them (``run.margins``), else computed from its PSDs
    (:func:`tropobound.stages.summaries.station_margins_of`).
    """
    if run.margins is not None:
        return run.margins.sort_values("min_margin_db", kind="stable").reset_index(drop=True)
    return station_margins_of(run.psd.values(), run.envelope["frequency"].values, run.envelope["bound"].values)


def model_table(run: RunOutputs | RunSummary) -> pd.DataFrame:
    """Return the model's table: the bound's parameters, its window, sampling and discrete form."""
    m = run.model
    white = m.get("white_var_m2", 0.0)
    rows = [
        ("model", m["model"]),
        ("sigma (m)", f"{m['sigma_m']:.5f}"),
        ("tau (s)", f"{m['tau_s']:.1f}"),
        ("tau (h)", f"{m['tau_s'] / 3600:.3f}"),
        *(
            [
                ("white PSD (m2/Hz, two-sided)", f"{m['white_level_m2_hz']:.5g}"),
                ("white sd per sample (m)", f"{white**0.5:.5f}"),
            ]
            if white > 0
            else []
        ),
        ("tau criterion", m["tau_criterion"]),
        ("window T1 (s)", f"{m['window_T1_s']:g}"),
        ("window T2 (s)", f"{m['window_T2_s']:g}"),
        ("sample interval (s)", f"{m['sample_interval_s']:g}"),
        ("discrete phi", f"{m['phi']:.8f}"),
        ("discrete q (m2)", f"{m['q_m2']:.6e}"),
        ("PSD convention", m["psd_convention"]),
        ("estimator", m["estimator"]),
        ("frequency band (Hz)", f"{m['frequency_band_hz'][0]:g} to {m['frequency_band_hz'][1]:.6g}"),
        ("smallest margin (dB)", f"{m['min_margin_db']:.3g} at {m['min_margin_frequency_hz']:.4g} Hz"),
        *(
            [
                ("coverage, in words", coverage_statement(m)),
                ("coverage requested", _level(m.get("coverage_requested"))),
                (
                    "coverage reached",
                    f"{_level(m['coverage_reached'])} ({m['n_units']} {m['held_out']} units held out)",
                ),
                ("confidence of the statement", _level(m.get("confidence"))),
                ("how the lift was set", str((m.get("coverage") or {}).get("coverage_method_means", ""))),
                (
                    "lift of the fitted bound (dB)",
                    f"{m['inflation']['db']:.3g} (calibration {m['inflation']['calibration_db']:.3g}, "
                    f"fixed margin {m['inflation']['margin_db']:.3g})",
                ),
            ]
            if "coverage_reached" in m
            else []
        ),
        *([("warnings", " ".join(m["warnings"]))] if m.get("warnings") else []),
        ("driving station / segment", f"{m['driving_station']} / {m['driving_segment']}"),
        ("stations / segments", f"{m['n_stations']} / {m['n_segments']}"),
        ("tropobound version", m["provenance"]["tropobound_version"]),
        (
            "input",
            ", ".join(m["provenance"]["input"])
            if isinstance(m["provenance"]["input"], list)
            else m["provenance"]["input"],
        ),
        ("input SHA-256", m["provenance"]["input_sha256"][:16] + "..."),
    ]
    if "bounds" in m:
        rows.insert(0, ("bounds (Kalman check)", "yes" if m["bounds"] else "NO: " + m["bounds_reason"]))
    return pd.DataFrame(rows, columns=["quantity", "value"])


def _level(p: float | None) -> str:
    from tropobound.tolerance import percent

    return "none (the paper's bound)" if not p else percent(p)


def coverage_statement(m: dict) -> str:
    """Return the model record's coverage claim in words, with its warning (``""`` for a record without one)."""
    c = m.get("coverage") or {}
    return " ".join(x for x in (c.get("statement", ""), c.get("warning", "")) if x)


def price_table(m: dict) -> pd.DataFrame:
    """Return the price curve (``coverage.json``'s ``price_curve``): the bound's sigma at each level, and how."""
    rows = [
        {
            "level": _level(p["level"]) + (" (requested)" if p["requested"] else ""),
            "method": p["method"],
            "lift (dB)": "" if p["lift_db"] is None else f"{p['lift_db']:.2f}",
            "sigma (cm)": "" if p["sigma_m"] is None else f"{100 * p['sigma_m']:.2f}",
            "reached": "" if p["reached"] is None else _level(p["reached"]),
            "why": p["why"],
        }
        for p in (m.get("coverage") or {}).get("price_curve") or []
    ]
    return pd.DataFrame(rows, columns=["level", "method", "lift (dB)", "sigma (cm)", "reached", "why"])


def conservatism_table(m: dict) -> pd.DataFrame:
    """Return what each conservative step costs in sigma (:func:`tropobound.stages.fit.conservatism_steps`)."""
    return pd.DataFrame(
        [
            {
                "step": r["step"],
                "sigma (cm)": f"{100 * r['sigma_m']:.2f}",
                "tau (h)": f"{r['tau_s'] / 3600:.2f}",
                "sigma / paper's": f"{r['sigma_ratio']:.3f}",
            }
            for r in m.get("conservatism", [])
        ]
    )


def criteria_table(m: dict) -> pd.DataFrame:
    """Return the FOGM each tau criterion picks and the tropospheric sd the user's filter predicts with it."""
    return pd.DataFrame(
        [
            {
                "tau criterion": r["criterion"] + (" *" if r["criterion"] == m["tau_criterion"] else ""),
                "tau (h)": f"{r['tau_s'] / 3600:.2f}",
                "sigma (cm)": f"{100 * r['sigma_m']:.2f}",
                "predicted zenith sd at mission end (cm)": f"{100 * r['predicted_sd_m']:.3f}",
            }
            for r in m.get("tau_criteria", [])
        ]
    )


def classification_table(run: RunOutputs | RunSummary) -> pd.DataFrame:
    """Return the number of segments per category."""
    return run.segments.groupby("category").size().rename("segments").reset_index()


def faults_table(run: RunOutputs | RunSummary) -> pd.DataFrame:
    """Return the faults excluded from the model: station, span, step and reason."""
    f = run.segments[run.segments["category"] == "fault"]
    cols = ["station", "start", "end", "step_m"] + [c for c in ("fault_z", "detection_delay_s") if c in f]
    out = f[cols + ["reason"]].reset_index(drop=True)
    if "detection_delay_s" in out:
        out = out.assign(detection_delay_s=out["detection_delay_s"] / 3600).rename(
            columns={"detection_delay_s": "real-time delay (h)", "fault_z": "statistic z"}
        )
    return out


def verify_table(run: RunOutputs | RunSummary) -> pd.DataFrame:
    """Return the Kalman check's table: the worst actual/predicted ratio, its verdict, where, and the bias bound."""
    v = run.verify
    rows = [
        ("worst actual/predicted variance", f"{v['worst_ratio']:.6f}"),
        ("held (<= 1 within 1e-9)", "HELD" if v["holds"] else "BROKEN"),
        ("where", ", ".join(f"{k} {w}" for k, w in v["where"].items())),
        ("worst tropospheric-only ratio", f"{v['worst_tropo_ratio']:.4f}"),
        ("segments checked", f"{v['n_segments_checked']} of {v['n_segments_in_envelope']}"),
    ]
    b = v.get("bias")
    if b and "model_alone" in b:
        wa, wb = b["model_alone"], b["model_plus_bias_term"]
        rows += [
            (
                "bias bound: largest |segment mean| (m)",
                f"{b['segment_mean_m']:.4f} ({b['segment_mean_where']['station']}, segment "
                f"{b['segment_mean_where']['segment']})",
            ),
            (
                "largest |mean| over a T1 window (m)",
                f"{b['window_mean_m']:.4f} (T1 = {b.get('window_s', float('nan')):g} s; includes slow FOGM excursions)",
            ),
            (
                "means kept, model alone: worst actual/predicted",
                f"{wa['worst_ratio']:.6f} -> {'covered' if wa['holds'] else 'NOT covered: needs a bias budget'}",
            ),
            (
                "means kept, model + bias term b^2 H(0) H(0)^T",
                f"{wb['worst_ratio']:.6f} -> {'HELD' if wb['holds'] else 'BROKEN'}",
            ),
        ]
    return pd.DataFrame(rows, columns=["check", "result"])


def comparison_table(run: RunSummary) -> pd.DataFrame:
    """Return the example filters designed with each candidate bound: predicted sd (cm) and the envelope's ratio.

    From ``verify/model_comparison.csv`` (:func:`tropobound.stages.verify.compare_models`);
    the run's own model is marked with ``*``.
    """
    c = run.comparison
    chosen = run.model["model"]
    out = c[["filter", "output"]].drop_duplicates().reset_index(drop=True)
    for kind, g in c.groupby("model", sort=False):
        g = g.set_index(["filter", "output"])
        label = f"{BOUND_NAMES.get(kind, kind)}{' *' if kind == chosen else ''}"
        keys = list(zip(out["filter"], out["output"]))
        out[f"{label}: predicted sd (cm)"] = [f"{100 * g.loc[k, 'predicted_sd_m']:.3f}" for k in keys]
        out[f"{label}: envelope / predicted"] = [f"{g.loc[k, 'ratio']:.4f}" for k in keys]
    return out


#: The exports' names in words.
EXPORT_NAMES = {
    "model": "the bound itself",
    "random_walk": "random walk (RTKLIB stats-prntrop)",
    "white_random_walk": "white + random walk",
}


def exports_table(exports: dict, verify: dict) -> pd.DataFrame:
    """One row per export of ``model/exports/troposphere.json``: its parameters, its price and its Kalman check.

    The bound's own check is ``verify`` (``verify/verify.json``).
    """

    def params(name: str, f: dict) -> str:
        if name == "random_walk":
            return f"K = {f['K_m_per_sqrt_s']:.4g} m/sqrt(s)"
        if name == "white_random_walk":
            return f"white {f['white_density_m_per_sqrt_hz']:.4g} m/sqrt(Hz), K = {f['K_m_per_sqrt_s']:.4g} m/sqrt(s)"
        fogm = exports["fogm"]
        return f"FOGM sigma {100 * fogm['sigma_m']:.2f} cm, tau {fogm['tau_s'] / 3600:.2f} h"

    base = exports["forms"]["model"]["predicted_sd_m"]
    return pd.DataFrame(
        [
            {
                "form": EXPORT_NAMES.get(name, name),
                "parameters": params(name, f),
                "predicted zenith sd (cm)": f"{100 * f['predicted_sd_m']:.3f}",
                "price (sd / the bound's)": f"{f['predicted_sd_m'] / base:.3f}",
                "Kalman check": ("holds" if (f["kalman_check"] or verify)["holds"] else "BROKEN")
                + f" ({(f['kalman_check'] or verify)['worst_tropo_ratio']:.3f} tropospheric)",
            }
            for name, f in exports["forms"].items()
        ]
    )


def held_out_table(units: list[dict]) -> pd.DataFrame:
    """One row per held-out unit that sets the envelope (``coverage.json``'s ``setting_units``), worst first."""
    return pd.DataFrame(
        [
            {
                "held out": r["unit"] + (f" (year {r['record_year']})" if r.get("record_year", -1) >= 0 else ""),
                **({"channel": r["channel"]} if "channel" in r else {}),
                "score (dB)": f"{r['score_db']:.3g}",
                "at (Hz)": f"{r['worst_frequency_hz']:.4g}",
                "median margin (dB)": "" if r["median_margin_db"] is None else f"{r['median_margin_db']:.3g}",
                "frequencies exceeding": f"{100 * r['fraction_exceeding_bound']:.2f} %",
            }
            for r in sorted(units, key=lambda r: -r["score_db"])
        ]
    )


def _si(units: str) -> str:
    """Return an SI unit as the reports print it (``m/s2`` -> ``m/s²``)."""
    return units.replace("s2", "s²")


def imu_lines_table(model: dict) -> pd.DataFrame:
    """Per line term.

    Frequency, width, variance, and the channel's N, sigma_G and predicted variance with and without its lines
    (``model.json``'s ``lines`` and ``without_lines``), each in its channel's unit.
    """
    rows = []
    for c, e in model["channels"].items():
        base, u = e.get("without_lines"), _si(e["units"])
        for x in e.get("lines", []):
            rows.append(
                {
                    "channel": c,
                    "line (Hz)": f"{x['f0_hz']:.4g}",
                    "width (Hz)": f"{x['width_hz']:.3g}",
                    "variance": f"{x['variance']:.3g} ({u})²",
                    "N with / without lines": f"{e['N']:.3g} / {base['N']:.3g} {u}/√Hz" if base else "",
                    "sigma_G with / without": f"{e['sigma_G']:.3g} / {base['sigma_G']:.3g} {u}" if base else "",
                    "predicted variance with / without": f"{e['stationary_variance']:.3g} / "
                    f"{base['stationary_variance']:.3g} ({u})²"
                    if base
                    else "",
                }
            )
    return pd.DataFrame(rows)


#: Per sensor kind: the datasheet-unit keys of ``model.json`` (white, FOGM sigma, random walk) and their units.
DATASHEET_TERMS = {
    "gyro": (
        ("arw_deg_per_sqrt_h", "deg/√h"),
        ("sigma_G_deg_per_h", "deg/h"),
        ("rrw_deg_per_h_per_sqrt_h", "deg/h/√h"),
    ),
    "accel": (
        ("vrw_m_per_s_per_sqrt_h", "m/s/√h"),
        ("sigma_G_mg", "mg"),
        ("rrw_m_per_s2_per_sqrt_h", "m/s²/√h"),
    ),
}


def imu_channel_table(model: dict) -> pd.DataFrame:
    """Return the bound per channel in SI units, each value with its channel's unit."""
    rows = []
    for c, e in model["channels"].items():
        u, rep = _si(e["units"]), e["bias_repeatability"]
        rows.append(
            {
                "channel": c,
                "N0 (Table 1; 2x the level)": f"{e['N0']:.4g} ({u})²/Hz",
                "FOGM sigma_G": f"{e['sigma_G']:.4g} {u}",
                "FOGM tau_G (s)": f"{e['tau_G_s']:.4g}",
                "random walk K": f"{e['K']:.4g} {u}/√s",
                "smallest margin (dB)": f"{e['min_margin_db']:.2g}",
                "lift (dB)": _lift_text(e),
                "coverage reached": _level(e.get("coverage", {}).get("coverage_reached")),
                "line tolerance (price)": _tolerance_text(e.get("coverage", {})),
                "turn-on bias repeatability": "" if rep is None else f"{rep:.3g} {u}",
            }
        )
    return pd.DataFrame(rows)


def _tolerance_text(cov: dict) -> str:
    """Return a channel's line tolerance and its price against fixed lines, or "" without lines."""
    tol, price = cov.get("line_tolerance", 0.0), cov.get("line_tolerance_price") or {}
    if not tol:
        return ""
    return (
        f"+-{100 * tol:.0f} % (variance x{price.get('variance_ratio', 1.0):.2f}, PSD up to "
        f"+{price.get('max_psd_db', 0.0):.1f} dB against fixed lines)"
    )


def _lift_text(entry: dict) -> str:
    """Return the channel's calibrated lift, dB: one number, or its range over frequency when shaped by the spread."""
    cov = entry.get("coverage", {})
    top = entry.get("inflation_db", 0.0)
    if cov.get("lift_shape") == "spread" and top > 0:
        return f"{cov['lift_db_min']:.3g} to {top:.3g} (by the recordings' spread)"
    return f"{top:.3g}"


def imu_datasheet_table(model: dict) -> pd.DataFrame:
    """Return the bound in each channel kind's datasheet units (:data:`DATASHEET_TERMS`), against the datasheet."""
    rows = []
    for c, e in model["channels"].items():
        du = e["datasheet_units"]
        white, fogm, rw = (f"{du[k]:.4g} {u}" for k, u in DATASHEET_TERMS[e["kind"]])
        ratio = e.get("bound_over_datasheet")
        below = e.get("datasheet_below_envelope_fraction")
        rows.append(
            {
                "channel": c,
                "white noise (ARW / VRW)": white,
                "FOGM sigma_G": fogm,
                "random walk": rw,
                "bound / datasheet PSD": "" if ratio is None else f"{ratio['min']:.3g} to {ratio['max']:.3g}",
                "datasheet below the data": "" if below is None else f"{100 * below:.0f} % of bins",
            }
        )
    return pd.DataFrame(rows)


def imu_summary_table(model: dict) -> pd.DataFrame:
    """Return the IMU model's header: recordings, band, PSD, objective, coverage and one row per warning."""
    return pd.DataFrame(
        [
            ("recordings", ", ".join(model["recordings"])),
            ("sample interval (s)", f"{model['sample_interval_s']:g}"),
            ("frequency band (Hz)", f"{model['frequency_band_hz'][0]:.3g} to {model['frequency_band_hz'][1]:.4g}"),
            ("PSD", f"{model['psd_convention']}, {model.get('psd_method', '')}"),
            ("objective", model["objective"]),
            ("datasheet", str(model.get("datasheet") or "none")),
            ("coverage requested", _level(model.get("coverage_requested"))),
            ("coverage reached", f"{_level(model.get('coverage_reached'))} ({model.get('n_units', 0)} recordings)"),
            ("confidence of the statement", _level(model.get("confidence"))),
            (
                "line tolerance",
                "each spectral line covered over its bin widened by the channel's tolerance (imu.bound."
                "line_tolerance, or the recordings' own spread of the line where larger): see the channel table",
            ),
            *((f"warning {i}", w) for i, w in enumerate(model.get("warnings", []), 1)),
        ],
        columns=["quantity", "value"],
    )


def imu_tables(model: dict) -> list[tuple[str, pd.DataFrame]]:
    """Return the IMU report's tables, titled, in page order (``model.json`` of the ``imu`` target)."""
    lines = imu_lines_table(model)
    setting = [r for e in model["channels"].values() for r in e.get("coverage", {}).get("setting_units", [])]
    return [
        ("The IMU model", imu_summary_table(model)),
        ("Bound per channel (SI units; N0 is Table 1's)", imu_channel_table(model)),
        *([("Spectral lines given their own term, and what each channel's lines save", lines)] if len(lines) else []),
        ("In datasheet units, against the datasheet", imu_datasheet_table(model)),
        (
            "Each recording held out in turn: the recordings setting the envelope, against the others' bound",
            held_out_table(setting),
        ),
    ]


def ranked_title(title: str, total: int, shown: int | None = None) -> str:
    """Return a ranked table's title with its count: every one of ``total`` rows, or the first ``shown`` of them."""
    if shown is None or shown >= total:
        return f"{title} (all {total})"
    return f"{title} (the first {shown} of {total}; every row in the HTML report and its csv)"


def unranked_title(title: str) -> str:
    """``title`` without the count :func:`ranked_title` adds: what its anchor is made from, stable across fleets."""
    return re.sub(r" \((all \d+|the first \d+ of \d+; [^)]*)\)$", "", title)


def groups_table(groups: list[dict]) -> pd.DataFrame:
    """``groups.json`` as a table: each group's bound, units, coverage and Kalman check (the global row first)."""
    rows = []
    for g in groups:
        reached = g.get("coverage_reached")
        rows.append(
            {
                "group": g["name"],
                "stations": len(g["stations"]),
                "units held out": f"{g.get('n_units')} {g.get('held_out', '')}",
                "sigma (cm)": f"{100 * g['sigma_m']:.2f}",
                "tau (h)": f"{g['tau_s'] / 3600:.2f}",
                "coverage requested": "" if g.get("coverage_requested") is None else f"{g['coverage_requested']:g}",
                "coverage reached": "" if reached is None else f"{reached:.3f}",
                "calibrated on": _calibrated_on(g),
                "Kalman check (envelope)": {True: "holds", False: "BROKEN", None: ""}[g.get("kalman_holds")],
                "note": g.get("warning") or ("the global model" if g["kind"] == "global" else ""),
            }
        )
    return pd.DataFrame(rows)


def _calibrated_on(g: dict) -> str:
    """Return what a group's lift was set from: the pool (its units, the pool test's p-value) or its own units."""
    if g["kind"] == "global" or g.get("fallback"):
        return ""
    if g.get("calibration") == "pooled":
        p = g.get("pool_p_value")
        return f"pooled ({g['calibration_units']} units{'' if p is None else f'; KS p {p:.2f}'})"
    return "its own units"


#: Raw column names of the run's tables -> the headers the reports show (units in brackets).
HEADERS = {
    "min_margin_db": "smallest margin (dB)",
    "at_hz": "at (Hz)",
    "lat": "latitude (deg)",
    "lon": "longitude (deg)",
    "height": "height (m)",
    "step_m": "step (m)",
    "fault_z": "fault statistic",
    "detection_delay_s": "detection delay (s)",
    "max_abs_segment_mean_m": "largest segment mean (m)",
    "max_abs_window_mean_m": "largest T1-window mean (m)",
    "mean_of_segment_means_m": "mean of segment means (m)",
    "score_db": "score (dB)",
    "worst_frequency_hz": "worst frequency (Hz)",
}


def human_headers(df: pd.DataFrame) -> pd.DataFrame:
    """Return the table with the report's headers (:data:`HEADERS`); the files keep their raw names."""
    return df.rename(columns={k: v for k, v in HEADERS.items() if k in df.columns})
