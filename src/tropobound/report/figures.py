"""The report's figures.

Figure 4 (segment PSDs, envelope, bound), the frontier, the Langel window (Figure 2), per-station series and PSDs, the
Kalman check, models compared, the IMU figures (Figure 5).

Figures are matplotlib ``Figure`` objects drawn without pyplot (so importing this module leaves
the user's backend alone), sized for print.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure

from tropobound.report.load import ImuOutputs, RunOutputs, RunSummary
from tropobound.report.tables import BOUND_NAMES
from tropobound.spectral.envelope import log_bin_max
from tropobound.spectral.window import langel
from tropobound.stages.summaries import segment_curves

__all__ = [
    "bound_label",
    "run_title",
    "fleet_figure_data",
    "fig_envelope",
    "fig_frontier",
    "fig_overview",
    "PAGE_FIGURES",
    "fig_window",
    "station_page_data",
    "fig_stations",
    "fig_station_psds",
    "fig_kalman",
    "fig_coverage",
    "fig_tail",
    "fig_models",
    "fig_imu_psd",
    "fig_imu_allan",
    "fig_imu_feasible",
    "PAGE",
    "WIDE",
    "CAT_COLOURS",
]

PAGE = (8.27, 11.69)  # A4 portrait, inches


WIDE = (8.27, 5.2)


CAT_COLOURS = {
    "wss": "#4c72b0",
    "slow": "#55a868",
    "unstable": "#8172b2",
    "fault": "#c44e52",
    "unclassified": "#999999",
}


def _minmax(t: np.ndarray, y: np.ndarray, bins: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """Min and max of each of ``bins`` consecutive chunks (gaps kept): a plot that hides no extreme."""
    n = y.size // bins * bins
    if n < bins * 2:
        return t, y
    yb = y[:n].reshape(bins, -1)
    tb = t[:n].reshape(bins, -1)[:, [0, -1]].ravel()
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            lo, hi = np.nanmin(yb, axis=1), np.nanmax(yb, axis=1)
    return tb, np.column_stack([lo, hi]).ravel()


def run_title(run: RunOutputs | RunSummary) -> str:
    """Return how the report names a run: its name, or the fleet run."""
    return f"run '{run.name}'" if run.name else "fleet run"


def bound_label(model: dict) -> str:
    """Return the bound's parameters in words: ``FOGM bound: sigma = 14.46 cm, tau = 6.24 h`` (+ the white sd)."""
    name, sigma_cm, tau_h = BOUND_NAMES[model["model"]], 100 * model["sigma_m"], model["tau_s"] / 3600
    text = f"{name} bound: sigma = {sigma_cm:.2f} cm, tau = {tau_h:.2f} h"
    if model.get("white_var_m2", 0.0) > 0:
        text += f", white {100 * model['white_var_m2'] ** 0.5:.2f} cm per sample"
    return text


def envelope_of(model: dict) -> str:
    """Return what the fleet envelope is the maximum of (``psd.confidence``, the model's ``psd_confidence``)."""
    p = float(model.get("psd_confidence", 0.0))
    return f"the segments' upper {p:g} confidence limits" if p else "the segment PSDs"


def envelope_label(model: dict) -> str:
    """Figure 4's legend for the envelope."""
    return f"envelope of {envelope_of(model)} (Eq. 19)"


def fleet_figure_data(run: RunOutputs, kind: str, margins: pd.DataFrame) -> dict:
    """Return the arrays and labels a fleet figure (``kind`` "envelope", "frontier" or "overview") is drawn from.

    Like :func:`station_page_data`, the figure's cache key is computed from
    them: after a rerun that changes none of them the figure is read back.
    """
    if kind == "envelope":
        f = run.envelope["frequency"].values
        curves = run.curves if run.curves is not None else segment_curves(run.psd.values(), f)
        m = run.model
        n_curves = int(curves.attrs.get("n_members", curves.sizes["member"]))
        return {
            "every": int(curves.attrs.get("every", 1)),
            "n_curves": n_curves,
            "frequency": f,
            "envelope": run.envelope["envelope"].values,
            "bound": run.envelope["bound"].values,
            "curve_frequency": curves["frequency"].values,
            "curve_psd": curves["psd"].values,
            "bound_label": bound_label(m),
            "envelope_label": envelope_label(m),
            **_unstable_data(run.envelope),
            "title": f"Segment PSDs and the bound, {run_title(run)} ({m['n_segments']} segments, "
            f"{m['n_stations']} stations)",
        }
    if kind == "frontier":
        fr = run.frontier
        return {
            "tau_s": fr["tau_s"].to_numpy(float),
            "sigma_m": fr["sigma_m"].to_numpy(float),
            "chosen": fr["chosen"].to_numpy(bool),
            "white": "white_level_m2_hz" in fr,
            "criterion": str(run.model["tau_criterion"]),
            "offered_sigma_m": float(run.model["sigma_m"]),
            "inflation_db": float(run.model.get("inflation", {}).get("db", 0.0)),
            "title": f"Feasible (tau, sigma) frontier, {run_title(run)}",
        }
    if kind == "overview":
        seg = run.segments[run.segments["in_envelope"].astype(bool)]
        r = run.residuals
        pos = pd.DataFrame({"lat": r["lat"].values, "lon": r["lon"].values}, index=r["station"].values.astype(str))
        pos = pos.reindex(margins["station"].astype(str))
        return {
            "std_m": seg["std_m"].to_numpy(float),
            "tau_s": seg["correlation_time_s"].to_numpy(float),
            "margin_db": margins["min_margin_db"].to_numpy(float),
            "lat": pos["lat"].to_numpy(float),
            "lon": pos["lon"].to_numpy(float),
            "title": f"The fleet: {len(margins)} stations, {len(seg)} segments in the envelope, {run_title(run)}",
        }
    raise ValueError(f"unknown fleet figure {kind!r}")


def _unstable_data(env) -> dict:
    """Return the unstable segments' periodogram envelope and the bound at its bins, where the fleet has any."""
    if "unstable_bound" not in env:
        return {}
    keep = env["unstable_envelope"].values > -np.inf
    return {
        "unstable_frequency": env["unstable_frequency"].values[keep],
        "unstable_envelope": env["unstable_envelope"].values[keep],
        "unstable_bound": env["unstable_bound"].values[keep],
    }


def _curves(ax, x: np.ndarray, ys, colours, lw: float, zorder: float = 1) -> None:
    """Draw many curves on log axes as one rasterised line collection (one image in a PDF, not one per curve).

    ``ys`` are curves over ``x`` (or ``(x, y)`` pairs); each is cut where it is
    not positive (a gap, as a line with NaN has); ``colours`` one per curve.
    """
    from matplotlib.collections import LineCollection

    segments, seg_colours = [], []
    for y, c in zip(ys, colours):
        xx, yy = y if isinstance(y, tuple) else (x, y)
        ok = np.isfinite(yy) & (yy > 0) & (xx > 0)
        edges = np.flatnonzero(np.diff(np.r_[0, ok.view(np.int8), 0]))
        for a, b in zip(edges[::2], edges[1::2]):
            if b - a > 1:
                segments.append(np.column_stack([xx[a:b], yy[a:b]]))
                seg_colours.append(c)
    ax.set_xscale("log")
    ax.set_yscale("log")
    if segments:
        ax.add_collection(LineCollection(segments, colors=seg_colours, linewidths=lw, zorder=zorder, rasterized=True))
        ax.autoscale_view()


def fig_envelope(data: dict) -> Figure:
    """Draw the paper's Figure 4: segment PSDs in grey, the envelope, the bound in red (:func:`fleet_figure_data`)."""
    fig = Figure(figsize=WIDE)
    ax = fig.subplots()
    f = data["frequency"]
    sel = f > 0
    pb = data["curve_psd"]
    _curves(ax, data["curve_frequency"], pb, ["0.75"] * len(pb), lw=0.4)
    ax.loglog(f[sel], data["envelope"][sel], color="k", lw=1.0, label=data["envelope_label"], zorder=2)
    ax.loglog(f[sel], data["bound"][sel], color="red", lw=1.6, zorder=3, label=data["bound_label"])
    if "unstable_frequency" in data:
        ax.loglog(
            data["unstable_frequency"],
            data["unstable_envelope"],
            "v",
            color="tab:blue",
            ms=4,
            zorder=4,
            label="unstable segments: periodogram envelope (upper limits, log bins)",
        )
        ax.loglog(data["unstable_frequency"], data["unstable_bound"], "--", color="red", lw=1.0, zorder=3)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("two-sided PSD (m$^2$/Hz)")
    ax.set_title(data["title"])
    ax.grid(True, which="both", lw=0.3)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return fig


def fig_frontier(data: dict) -> Figure:
    """Return the tightest bound per FOGM correlation time and the chosen point (:func:`fleet_figure_data`)."""
    fig = Figure(figsize=WIDE)
    ax = fig.subplots()
    tau_h, sigma_cm, chosen = data["tau_s"] / 3600, 100 * data["sigma_m"], data["chosen"]
    white = data["white"]
    ax.semilogx(
        tau_h,
        sigma_cm,
        color="k",
        lw=1.2,
        label="FOGM sigma of the tightest FOGM + white bound" if white else "smallest bounding sigma",
    )
    ax.plot(
        tau_h[chosen],
        sigma_cm[chosen],
        "o",
        color="red",
        ms=7,
        label=f"chosen ({data['criterion']}): {sigma_cm[chosen][0]:.2f} cm, {tau_h[chosen][0]:.2f} h",
    )
    if data.get("inflation_db"):
        ax.plot(
            tau_h[chosen],
            [100 * data["offered_sigma_m"]],
            "^",
            color="darkred",
            ms=7,
            label=f"offered, lifted {data['inflation_db']:.2f} dB: {100 * data['offered_sigma_m']:.2f} cm",
        )
    ax.set_xlabel("FOGM correlation time tau (h)")
    ax.set_ylabel("FOGM sigma (cm)" if white else "smallest bounding sigma (cm)")
    ax.set_title(data["title"])
    ax.set_ylim(0, max(min(sigma_cm.max(), 5 * sigma_cm[chosen][0]), 110 * data.get("offered_sigma_m", 0.0)))
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_overview(data: dict) -> Figure:
    """Return the fleet at a glance: distributions of segment sigma and tau, of station margins, and a station map.

    Drawn from :func:`fleet_figure_data`; the map colours each station by
    its smallest margin to the bound (dB,
    :func:`tropobound.report.tables.station_margins`), so the stations that
    set the bound stand out at any fleet size.
    """
    fig = Figure(figsize=(11.0, 7.5))
    (a1, a2), (a3, a4) = fig.subplots(2, 2)
    std = data["std_m"]
    a1.hist(100 * std[np.isfinite(std)], bins=40, color="0.4")
    a1.set_xlabel("segment standard deviation (cm)")
    a1.set_ylabel("segments")
    tau_h = data["tau_s"] / 3600
    tau_h = tau_h[np.isfinite(tau_h) & (tau_h > 0)]  # inf: the ACF never fell to 1/e within the segment
    if tau_h.size:
        a2.hist(tau_h, bins=np.geomspace(tau_h.min() * 0.99, tau_h.max() * 1.01, 40), color="0.4")
        a2.set_xscale("log")
    a2.set_xlabel("segment correlation time (h)")
    m = data["margin_db"]
    fin = np.isfinite(m)
    a3.hist(m[fin], bins=40, color="0.4")
    a3.set_xlabel("station's smallest margin to the bound (dB)")
    a3.set_ylabel("stations")
    sc = a4.scatter(data["lon"], data["lat"], c=np.where(fin, m, np.nan), s=12, cmap="viridis", vmin=0)
    fig.colorbar(sc, ax=a4, label="smallest margin (dB)")
    a4.set_xlabel("longitude (deg)")
    a4.set_ylabel("latitude (deg)")
    a4.set_title("stations, coloured by margin (dark: closest to the bound)", fontsize=9)
    fig.suptitle(data["title"], fontsize=11)
    fig.tight_layout()
    return fig


def fig_window(T1: float, T2: float) -> Figure:
    """Return the paper's Figure 2: the Langel window with the chosen T1 and T2."""
    fig = Figure(figsize=(8.27, 3.6))
    ax = fig.subplots()
    tau = np.linspace(-1.3 * T2, 1.3 * T2, 2001)
    ax.plot(tau / 3600, langel(tau, T1, T2), color="k")
    for v, lab in ((T1, "T1"), (T2, "T2")):
        for sgn in (-1, 1):
            ax.axvline(sgn * v / 3600, color="0.5", ls="--", lw=0.8)
        ax.text(v / 3600, 1.03, f"{lab} = {v / 3600:g} h", ha="center", fontsize=8)
    ax.set_xlabel("lag (h)")
    ax.set_ylabel("Lambda (Eq. 11-12)")
    ax.set_ylim(-0.05, 1.12)
    ax.set_title("Langel window applied to every segment ACF")
    fig.tight_layout()
    return fig


def station_page_data(run: RunOutputs, kind: str, stations: list[str]) -> dict:
    """Return the arrays one per-station page is drawn from (and its cache key is computed from)."""
    if kind == "stations":
        idx = {str(s): i for i, s in enumerate(run.residuals["station"].values)}
        return {
            "stations": list(stations),
            "time": run.residuals["time"].values,
            "residual": run.residuals["residual"].isel(station=[idx[s] for s in stations]).values,
            "segments": [
                run.segments.loc[run.segments["station"] == s, ["start", "end", "category"]].to_dict("list")
                for s in stations
            ],
        }
    return {
        "stations": list(stations),
        "frequency": run.envelope["frequency"].values,
        "bound": run.envelope["bound"].values,
        "psd": [run.psd[s]["psd"].values for s in stations],
        "category": [[str(c) for c in run.psd[s]["category"].values] for s in stations],
        "in_envelope": [run.psd[s]["in_envelope"].values.astype(bool) for s in stations],
    }


def _page_size(n: int, per_row: int, full_rows: int = 8) -> tuple[float, float]:
    """Return a station page's size.

    The full page for ``full_rows`` rows of panels, shorter for fewer (a page of one station is not one panel stretched
    over a page).
    """
    rows = max(1, int(np.ceil(n / per_row)))
    full = int(np.ceil(full_rows / per_row)) if per_row > 1 else full_rows
    return PAGE[0], PAGE[1] * max(min(rows, full), 2) / full


def _segment_marks(ax, seg: dict) -> None:
    """Shade a station's segments by category (faults darker) and dash each non-fault segment's start.

    One collection each for the shading and the dashes (not an artist per segment): x in dates, y the axes' height.
    """
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.dates import date2num

    a = date2num(np.asarray(seg["start"], dtype="datetime64[ns]"))
    b = date2num(np.asarray(seg["end"], dtype="datetime64[ns]"))
    fault = np.asarray(seg["category"], dtype=object) == "fault"
    colours = [
        (CAT_COLOURS["fault"], 0.35) if f else (CAT_COLOURS.get(c, "0.9"), 0.08) for c, f in zip(seg["category"], fault)
    ]
    to_axes = ax.get_xaxis_transform()  # x in data (dates), y from 0 to 1 of the axes
    spans = [[(x0, 0.0), (x0, 1.0), (x1, 1.0), (x1, 0.0)] for x0, x1 in zip(a, b)]
    ax.add_collection(
        PolyCollection(spans, facecolors=[to_rgba(c, alpha) for c, alpha in colours], linewidths=0, transform=to_axes)
    )
    starts = [[(x0, 0.0), (x0, 1.0)] for x0 in a[~fault]]
    ax.add_collection(LineCollection(starts, colors="red", linestyles="--", linewidths=0.8, transform=to_axes))


def fig_stations(data: dict) -> Figure:
    """Time series with segment boundaries and faults shaded (the paper's Figures 3 and 6)."""
    stations = data["stations"]
    fig = Figure(figsize=_page_size(len(stations), per_row=1))
    # one time axis for the page (the stations share the run's epochs): its dates are placed and labelled once
    axes = fig.subplots(len(stations), 1, squeeze=False, sharex=True)
    t = data["time"]
    for ax, s, y, seg in zip(axes[:, 0], stations, data["residual"], data["segments"]):
        tt, yy = _minmax(t, y)
        ax.plot(tt, 100 * yy, color="k", lw=0.3, rasterized=True)
        _segment_marks(ax, seg)
        cats = pd.Series(seg["category"], dtype=object).value_counts().to_dict()
        title = f"{s}: " + ", ".join(f"{n} {c}" for c, n in cats.items())
        ax.set_title(title, fontsize=8, loc="left", y=1.0)  # a fixed place: no search over the axes below it
        ax.set_ylabel("cm", fontsize=8)
        ax.tick_params(labelsize=8)
    axes[-1, 0].set_xlabel("time (UTC); dashed: segment starts; red shading: faults (excluded)")
    h = fig.get_figheight()  # margins in inches, so a short page keeps its labels
    fig.subplots_adjust(left=0.08, right=0.98, top=1 - 0.35 / h, bottom=0.58 / h, hspace=0.55)  # no tight_layout
    return fig


def fig_station_psds(data: dict) -> Figure:
    """Each station's segment PSDs against the fleet bound."""
    stations = data["stations"]
    n = len(stations)
    cols = 2
    rows = int(np.ceil(n / cols))
    fig = Figure(figsize=_page_size(n, per_row=cols))
    axes = fig.subplots(rows, cols, squeeze=False)
    f = data["frequency"]
    sel = f > 0
    for k, ax in enumerate(axes.ravel()):
        if k >= n:
            ax.axis("off")
            continue
        drawn = [
            (log_bin_max(f, p), CAT_COLOURS.get(cat, "0.5"))
            for p, cat, inside in zip(data["psd"][k], data["category"][k], data["in_envelope"][k])
            if inside
        ]
        _curves(ax, f, [c for c, _ in drawn], [colour for _, colour in drawn], lw=0.6)
        ax.loglog(f[sel], data["bound"][sel], color="red", lw=1.2)
        ax.set_title(stations[k], fontsize=8, y=1.0)
        ax.minorticks_off()
        ax.tick_params(labelsize=8)
        ax.grid(True, which="both", lw=0.2)
    fig.supxlabel("frequency (Hz)", fontsize=8)
    fig.supylabel("two-sided PSD (m$^2$/Hz); red: fleet bound", fontsize=8)
    fig.subplots_adjust(left=0.1, right=0.98, top=0.97, bottom=0.06, hspace=0.45, wspace=0.25)
    return fig


def fig_kalman(run: RunOutputs | RunSummary) -> Figure:
    """Predicted against actual variance for every station, segment and output, and the tropospheric part alone."""
    fig = Figure(figsize=WIDE)
    (ax, ax2) = fig.subplots(1, 2)
    s = run.verify_summary
    seg = s[s["segment"] >= 0]
    env = s[s["segment"] < 0]
    for name, marker in (("gnss", "o"), ("gnss_ins", "s")):
        d = seg[seg["filter"] == name]
        ax.loglog(d["predicted_m2"], d["actual_m2"], marker, ms=3, alpha=0.5, label=f"{name}: segments")
        e = env[env["filter"] == name]
        ax.loglog(e["predicted_m2"], e["actual_m2"], marker, ms=8, mfc="none", color="k", label=f"{name}: envelope")
        ax2.hist(d["tropo_ratio"], bins=40, range=(0, 1.2), alpha=0.6, label=name)
    lo = float(min(s["predicted_m2"].min(), s["actual_m2"].min()))
    hi = float(max(s["predicted_m2"].max(), s["actual_m2"].max()))
    ax.plot([lo, hi], [lo, hi], color="red", lw=1, label="actual = predicted")
    ax2.axvline(1.0, color="red", lw=1)
    v = run.verify
    fig.suptitle(
        f"Kalman check, {run_title(run)}: worst actual/predicted = {v['worst_ratio']:.4f} -> "
        f"{'HELD' if v['holds'] else 'BROKEN'}; tropospheric part alone: worst {v['worst_tropo_ratio']:.3f}",
        fontsize=9,
    )
    ax.set_xlabel("predicted variance (m$^2$)")
    ax.set_ylabel("actual variance (m$^2$)")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    ax2.set_xlabel("tropospheric actual / predicted\n(per segment and output)")
    ax2.set_ylabel("count")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_coverage(run: RunSummary) -> Figure:
    """Held-out margins per frequency: each unit setting the envelope against the bound refitted without it."""
    fig = Figure(figsize=WIDE)
    ax = fig.subplots()
    c = run.coverage_margins
    for (unit, year), g in c.groupby(["unit", "record_year"], sort=False):
        sel = (g["frequency_hz"] > 0) & np.isfinite(g["margin_db"])
        ax.semilogx(g["frequency_hz"][sel], g["margin_db"][sel], lw=0.8, label=unit + (f" {year}" if year >= 0 else ""))
    rec = run.coverage
    lift = rec["applied_db"]
    ax.axhline(0.0, color="k", lw=0.8)
    if lift:
        ax.axhline(-lift, color="red", lw=1.2, ls="--", label=f"-{lift:.2f} dB: covered by the lifted model")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("bound refitted without the unit / its envelope (dB)")
    ax.set_title(
        f"Held-out coverage, {run_title(run)}: {rec['n_units']} {rec['held_out']} units, reached "
        f"{100 * rec['coverage_reached']:.1f} %"
        + (f" of {100 * rec['coverage_requested']:g} %" if rec["coverage_requested"] else ""),
        fontsize=9,
    )
    ax.grid(True, which="both", lw=0.3)
    if len(ax.get_lines()) <= 25:
        ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    return fig


def fig_tail(run: RunSummary) -> Figure:
    """Return the tail diagnostics of the calibration: the mean-excess plot and the GPD's QQ plot (coverage.json)."""
    from tropobound.tolerance import mean_excess

    rec = run.coverage
    tail = rec["tail"]
    scores = np.asarray(rec["calibration_scores_db"], dtype=float)
    fig = Figure(figsize=WIDE)
    me, qq = fig.subplots(1, 2)
    u = np.sort(scores)[:-3]  # every threshold with at least three scores above it
    me.plot(u, mean_excess(scores, u), "o-", ms=3, lw=0.8, label="mean excess of the calibration scores")
    me.axvline(tail["threshold_db"], color="red", ls="--", lw=1, label=f"threshold ({tail['n_exceedances']} above)")
    me.set_xlabel("threshold u (dB)")
    me.set_ylabel("mean of score - u over scores > u (dB)")
    me.set_title("Mean excess: straight and not rising beyond the threshold for a GPD tail", fontsize=8)
    y = np.asarray(tail["excesses_db"], dtype=float)
    p = (np.arange(1, y.size + 1) - 0.5) / y.size
    from scipy.stats import genpareto

    model = genpareto.ppf(p, tail["shape"], scale=tail["scale_db"])
    qq.plot(model, y, "o", ms=3, label="excesses over the threshold")
    top = float(max(model.max(), y.max()))
    qq.plot([0, top], [0, top], "k-", lw=0.8, label="the fitted GPD")
    qq.set_xlabel(f"GPD quantile (shape {tail['shape']:.2f}, scale {tail['scale_db']:.2f} dB)")
    qq.set_ylabel("excess (dB)")
    qq.set_title(
        f"QQ: 1 - {tail['exceedance']:.3g} quantile {tail['quantile_db']:.2f} dB, upper limit "
        f"{tail['upper_db']:.2f} dB at {tail['confidence']:g}",
        fontsize=8,
    )
    for ax in (me, qq):
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"Tail of the held-out scores, {run_title(run)}", fontsize=9)
    fig.tight_layout()
    return fig


def _psd_figure(fig: Figure, ax, title: str) -> Figure:
    """Return a log-log PSD axis finished: labels (two-sided, m2/Hz), title, grid, legend."""
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("two-sided PSD (m$^2$/Hz)")
    ax.set_title(title)
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_models(runs: list[RunOutputs | RunSummary]) -> Figure:
    """Return the residual models compared: one bound per model."""
    fig = Figure(figsize=WIDE)
    ax = fig.subplots()
    for r in runs:
        f = r.envelope["frequency"].values
        sel = f > 0
        (line,) = ax.loglog(
            f[sel],
            r.envelope["bound"].values[sel],
            lw=1.4,
            label=f"{r.name}: {bound_label(r.model)}",
        )
        ax.loglog(f[sel], r.envelope["envelope"].values[sel], lw=0.6, color=line.get_color(), alpha=0.6)
    return _psd_figure(fig, ax, "Residual models compared: envelopes (thin) and bounds (thick)")


def fig_groups(run: RunSummary) -> Figure:
    """Return the bounds per group on one figure (the global bound thick, black), log-log."""
    from tropobound.noise.models import model_from_components

    fig = Figure(figsize=WIDE)
    ax = fig.subplots()
    f = run.envelope["frequency"].values
    sel = f > 0
    dt = float(run.model["sample_interval_s"])
    ax.loglog(
        f[sel], run.envelope["bound"].values[sel], lw=2.2, color="black", label=f"global: {bound_label(run.model)}"
    )
    for g in run.groups[1:]:
        if g.get("fallback"):
            continue
        psd = model_from_components(g["components"]).sampled_psd(f, dt)
        ax.loglog(
            f[sel],
            psd[sel],
            lw=1.2,
            label=f"{g['name']}: sigma {100 * g['sigma_m']:.2f} cm, tau {g['tau_s'] / 3600:.2f} h",
        )
    return _psd_figure(fig, ax, "Bounds per group (bound.groups) and the global bound")


def _imu_panels(imu: ImuOutputs, draw, xlabel: str, ylabel: str, title=lambda c, e: f"{c} ({e['units']})") -> Figure:
    """One panel per channel, two columns; ``draw(ax, channel, entry)`` draws its curves."""
    chans = [str(c) for c in imu.envelope["channel"].values]
    rows = int(np.ceil(len(chans) / 2))
    fig = Figure(figsize=(8.27, 2.9 * rows + 0.6))
    axes = fig.subplots(rows, 2 if len(chans) > 1 else 1, squeeze=False)
    axes = axes.ravel()
    for ax in axes[len(chans) :]:
        ax.axis("off")
    for ax, c in zip(axes, chans):
        e = imu.model["channels"][c]
        draw(ax, c, e)
        ax.set_title(title(c, e), fontsize=8)
        ax.tick_params(labelsize=8)
        ax.grid(True, which="both", lw=0.2)
    axes[0].legend(fontsize=8)
    fig.supxlabel(xlabel, fontsize=8)
    fig.supylabel(ylabel, fontsize=8)
    fig.tight_layout()
    return fig


def fig_imu_psd(imu: ImuOutputs) -> Figure:
    """Return the paper's Figure 5 per channel: every recording's PSD (grey), the datasheet (black), the bound (red)."""
    from tropobound.stages.imu import composite_model, spec_for

    env = imu.envelope
    f = env["frequency"].values
    dt = env.attrs["sample_interval_s"]

    def draw(ax, c: str, e: dict) -> None:
        for s in imu.spectra:
            ax.loglog(s["frequency"].values, s["psd"].sel(channel=c).values, color="0.6", lw=0.6)
        ax.loglog(
            f,
            env["envelope"].sel(channel=c).values,
            color="0.35",
            lw=0.7,
            ls="--",
            label="envelope of upper conf. limits",
        )
        if imu.model.get("datasheet"):
            ax.loglog(
                f,
                spec_for(imu.model["datasheet"], e["kind"]).sampled_psd(f, dt),
                color="k",
                lw=1.0,
                label=f"datasheet: {imu.model['datasheet']}",
            )
        label = "bound (Eq. 26 + lines)" if e.get("lines") else "bound (Eq. 26)"
        ax.loglog(f, composite_model(e).sampled_psd(f, dt), color="red", lw=1.4, label=label)

    return _imu_panels(
        imu,
        draw,
        "frequency (Hz)",
        "two-sided PSD (each panel's unit$^2$/Hz); grey: recordings",
        title=lambda c, e: f"{c} ({e['units']}): margin {e['min_margin_db']:.2g} dB",
    )


def fig_imu_allan(imu: ImuOutputs) -> Figure:
    """Allan deviation of every recording (grey), of the datasheet model (black) and of the bound (red)."""
    from tropobound.noise.allan import model_avar
    from tropobound.stages.imu import composite_model, spec_for

    taus = imu.spectra[0]["tau"].values
    T = np.geomspace(taus[0], taus[-1], 200)

    def draw(ax, c: str, e: dict) -> None:
        for s in imu.spectra:
            ax.loglog(s["tau"].values, s["adev"].sel(channel=c).values, color="0.6", lw=0.6)
        if imu.model.get("datasheet"):
            ax.loglog(
                T,
                np.sqrt(model_avar(spec_for(imu.model["datasheet"], e["kind"]), T)),
                color="k",
                lw=1.0,
                label=f"datasheet: {imu.model['datasheet']}",
            )
        ax.loglog(T, np.sqrt(model_avar(composite_model(e), T)), color="red", lw=1.4, label="bound")

    return _imu_panels(imu, draw, "averaging time (s)", "Allan deviation (each panel's unit); grey: recordings")


def fig_imu_feasible(imu: ImuOutputs) -> Figure:
    """Return the feasible set: for each tau_G, the tightest bound's objective, per channel."""
    fig = Figure(figsize=WIDE)
    ax = fig.subplots()
    for c, d in imu.feasible.groupby("channel", sort=False):
        (line,) = ax.semilogx(d["tau_g_s"], d["objective"], lw=1.0, label=str(c))
        best = d.loc[d["objective"].idxmin()]
        ax.plot(best["tau_g_s"], best["objective"], "o", color=line.get_color())
    ax.set_xlabel("FOGM correlation time tau_G (s)")
    ax.set_ylabel("mean ratio bound / envelope (objective)")
    ax.set_title("Feasible white + FOGM + random-walk bounds, one linear program per tau_G (dots: chosen)", fontsize=9)
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    return fig


#: The figures drawn from data alone, by kind: the fleet's (:func:`fleet_figure_data`) and the
#: per-station pages (:func:`station_page_data`). Their pages are cached on that data.
PAGE_FIGURES = {
    "envelope": fig_envelope,
    "frontier": fig_frontier,
    "overview": fig_overview,
    "stations": fig_stations,
    "station_psds": fig_station_psds,
}
