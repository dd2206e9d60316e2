"""Reports an integrity engineer can sign off: PDF and standalone HTML built from a run's outputs.

Figures are matplotlib ``Figure`` objects drawn without pyplot (so importing this module leaves
the user's backend alone), sized for print; every figure is written as a
PNG (for the HTML page and Snakemake's report) and placed on a PDF page. Text
from the data (station names, attributes, paths) is escaped in HTML.
"""

from __future__ import annotations

import base64
import html
import io
import json
import multiprocessing
import shutil
from dataclasses import dataclass
from pathlib import Path

import matplotlib.image
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.figure import Figure

from .ids import id_path  # noqa: E402
from .io import read_table  # noqa: E402
from .window import langel  # noqa: E402

__all__ = [
    "RunOutputs",
    "RunSummary",
    "load_run",
    "load_summary",
    "station_margins",
    "draw_figures",
    "assemble_reports",
    "build_reports",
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
INDEX = "index.json"  # the figure directory's list of figures, in report order
MARGINS = "margins.csv"


@dataclass
class RunOutputs:
    """Everything the figures of one run (one residual set, one bound) are drawn from.

    ``verify`` and ``verify_summary`` are only needed by the final report
    (:func:`assemble_reports`), not by :func:`draw_figures`.
    """

    name: str
    model: dict
    envelope: xr.Dataset
    frontier: pd.DataFrame
    segments: pd.DataFrame
    residuals: xr.Dataset
    psd: dict  # station -> xarray.Dataset of its segment PSDs
    verify: dict | None = None
    verify_summary: pd.DataFrame | None = None


@dataclass
class RunSummary:
    """The small outputs of one run that the final report reads: no PSD or residual arrays."""

    name: str
    model: dict
    envelope: xr.Dataset
    segments: pd.DataFrame
    verify: dict
    verify_summary: pd.DataFrame
    margins: pd.DataFrame
    figures: list  # dicts from the figure directory's index: name, section, caption, png, pdf
    figdir: Path


def load_run(name: str, prefix: str | Path, verify: bool = True, psd_files: list | None = None) -> RunOutputs:
    """Read a run's outputs from ``prefix`` (e.g. ``results/`` or ``results/gpt2w/``).

    With ``verify`` False the model is the fit before the Kalman check
    (``model/fit.json``); otherwise the checked ``model/fleet_model.json``
    and the check itself. ``psd_files`` are the station PSD files to read
    (the workflow passes its own outputs); by default the stations of the
    segment table, each as ``psd/{station}.nc`` under ``prefix`` with its id
    checked (:func:`tropobound.ids.id_path`), so no path comes from the data.
    """
    p = Path(prefix)
    segs = read_table(p / "segments.csv")
    if psd_files is None:
        psd_files = [id_path(p / "psd", s, ".nc") for s in sorted(segs["station"].unique())]
    psd = {}
    for f in psd_files:
        ds = xr.load_dataset(f, engine="netcdf4")
        psd[str(ds["station"].values)] = ds
    return RunOutputs(
        name=name,
        model=json.loads((p / "model" / ("fleet_model.json" if verify else "fit.json")).read_text()),
        envelope=xr.load_dataset(p / "envelope.nc", engine="netcdf4"),
        frontier=pd.read_csv(p / "model" / "frontier.csv"),
        segments=segs,
        residuals=xr.load_dataset(p / "data" / "residuals.nc", engine="netcdf4"),
        psd=dict(sorted(psd.items())),
        verify=json.loads((p / "verify" / "verify.json").read_text()) if verify else None,
        verify_summary=read_table(p / "verify" / "summary.csv") if verify else None,
    )


def load_summary(name: str, prefix: str | Path, figdir: str | Path) -> RunSummary:
    """Read what the final report needs of a run: model, segments, Kalman check, and its figure directory."""
    p, d = Path(prefix), Path(figdir)
    return RunSummary(
        name=name,
        model=json.loads((p / "model" / "fleet_model.json").read_text()),
        envelope=xr.load_dataset(p / "envelope.nc", engine="netcdf4"),
        segments=read_table(p / "segments.csv"),
        verify=json.loads((p / "verify" / "verify.json").read_text()),
        verify_summary=read_table(p / "verify" / "summary.csv"),
        margins=read_table(d / MARGINS),
        figures=json.loads((d / INDEX).read_text()),
        figdir=d,
    )


def station_margins(run: RunOutputs) -> pd.DataFrame:
    """Per station: the smallest margin (dB) of the bound over its non-fault segment PSDs, closest first."""
    f = run.envelope["frequency"].values
    bound = run.envelope["bound"].values
    rows = []
    for s, ds in run.psd.items():
        keep = ds["in_envelope"].values.astype(bool)
        if not keep.any():
            rows.append({"station": s, "min_margin_db": np.inf, "at_hz": np.nan, "segment": -1})
            continue
        p = ds["psd"].values[keep]
        with np.errstate(divide="ignore", invalid="ignore"):
            m = np.where(p > 0, 10 * np.log10(bound[None, :] / p), np.inf)
        k, j = np.unravel_index(np.argmin(m), m.shape)
        rows.append(
            {
                "station": s,
                "min_margin_db": float(m[k, j]),
                "at_hz": float(f[j]),
                "segment": int(ds["segment"].values[keep][k]),
            }
        )
    return pd.DataFrame(rows).sort_values("min_margin_db", kind="stable").reset_index(drop=True)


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


def _logmax(f: np.ndarray, p: np.ndarray, n: int = 300) -> tuple[np.ndarray, np.ndarray]:
    """Maximum of ``p`` (last axis) in ``n`` log-spaced frequency bins over ``f > 0``: a lighter curve that is
    never below the data, so a plotted bound that clears it clears the data."""
    sel = f > 0
    f, p = f[sel], p[..., sel]
    if f.size <= n:
        return f, p
    edges = np.geomspace(f[0], f[-1] * (1 + 1e-12), n + 1)
    idx = np.clip(np.searchsorted(edges, f, side="right") - 1, 0, n - 1)
    keep = np.unique(idx)
    out = np.full(p.shape[:-1] + (keep.size,), -np.inf)
    for j, b in enumerate(keep):
        out[..., j] = p[..., idx == b].max(axis=-1)
    centre = np.sqrt(edges[keep] * edges[keep + 1])
    return centre, out


def _title(run: RunOutputs | RunSummary) -> str:
    return f"run '{run.name}'" if run.name else "fleet run"


def fig_envelope(run: RunOutputs) -> Figure:
    """The paper's Figure 4: every segment PSD in grey, the envelope, the bound in red."""
    fig = Figure(figsize=WIDE)
    ax = fig.subplots()
    f = run.envelope["frequency"].values
    sel = f > 0
    for ds in run.psd.values():
        keep = ds["in_envelope"].values.astype(bool)
        if keep.any():
            fb, pb = _logmax(f, ds["psd"].values[keep])
            ax.loglog(fb, np.where(pb > 0, pb, np.nan).T, color="0.75", lw=0.4, zorder=1, rasterized=True)
    ax.loglog(f[sel], run.envelope["envelope"].values[sel], color="k", lw=1.0, label="envelope (Eq. 19)", zorder=2)
    m = run.model
    ax.loglog(
        f[sel],
        run.envelope["bound"].values[sel],
        color="red",
        lw=1.6,
        zorder=3,
        label=f"FOGM bound: sigma = {100 * m['sigma_m']:.2f} cm, tau = {m['tau_s'] / 3600:.2f} h",
    )
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("two-sided PSD (m$^2$/Hz)")
    ax.set_title(f"Segment PSDs and the bound, {_title(run)} ({m['n_segments']} segments, {m['n_stations']} stations)")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return fig


def fig_frontier(run: RunOutputs) -> Figure:
    fig = Figure(figsize=WIDE)
    ax = fig.subplots()
    fr = run.frontier
    ax.semilogx(fr["tau_s"] / 3600, 100 * fr["sigma_m"], color="k", lw=1.2, label="smallest bounding sigma")
    c = fr[fr["chosen"]]
    ax.plot(
        c["tau_s"] / 3600,
        100 * c["sigma_m"],
        "o",
        color="red",
        ms=7,
        label=f"chosen ({run.model['tau_criterion']}): {100 * c['sigma_m'].iloc[0]:.2f} cm, "
        f"{c['tau_s'].iloc[0] / 3600:.2f} h",
    )
    ax.set_xlabel("FOGM correlation time tau (h)")
    ax.set_ylabel("smallest bounding sigma (cm)")
    ax.set_title(f"Feasible (tau, sigma) frontier, {_title(run)}")
    ax.set_ylim(0, min(100 * fr["sigma_m"].max(), 5 * 100 * c["sigma_m"].iloc[0]))
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_window(T1: float, T2: float) -> Figure:
    """The paper's Figure 2: the Langel window with the chosen T1 and T2."""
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
    """The arrays one per-station page is drawn from (and its cache key is computed from)."""
    if kind == "stations":
        idx = {str(s): i for i, s in enumerate(run.residuals["station"].values)}
        return {
            "stations": list(stations),
            "time": run.residuals["time"].values,
            "residual": run.residuals["residual"].values[[idx[s] for s in stations]],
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


def fig_stations(data: dict) -> Figure:
    """Time series with segment boundaries and faults shaded (the paper's Figures 3 and 6)."""
    stations = data["stations"]
    fig = Figure(figsize=PAGE)
    axes = fig.subplots(len(stations), 1, squeeze=False)
    t = data["time"]
    for ax, s, y, seg in zip(axes[:, 0], stations, data["residual"], data["segments"]):
        tt, yy = _minmax(t, y)
        ax.plot(tt, 100 * yy, color="k", lw=0.3, rasterized=True)
        for a, b, cat in zip(seg["start"], seg["end"], seg["category"]):
            a, b = np.datetime64(a), np.datetime64(b)
            if cat == "fault":
                ax.axvspan(a, b, color=CAT_COLOURS["fault"], alpha=0.35, lw=0)
            else:
                ax.axvline(a, color="red", ls="--", lw=0.8)
                ax.axvspan(a, b, color=CAT_COLOURS.get(cat, "0.9"), alpha=0.08, lw=0)
        cats = pd.Series(seg["category"], dtype=object).value_counts().to_dict()
        ax.set_title(f"{s}: " + ", ".join(f"{n} {c}" for c, n in cats.items()), fontsize=8, loc="left")
        ax.set_ylabel("cm", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[-1, 0].set_xlabel("time (UTC); dashed: segment starts; red shading: faults (excluded)")
    fig.subplots_adjust(left=0.08, right=0.98, top=0.97, bottom=0.05, hspace=0.55)  # no tight_layout: one draw
    return fig


def fig_station_psds(data: dict) -> Figure:
    """Each station's segment PSDs against the fleet bound."""
    stations = data["stations"]
    n = len(stations)
    cols = 2
    rows = int(np.ceil(n / cols))
    fig = Figure(figsize=PAGE)
    axes = fig.subplots(rows, cols, squeeze=False)
    f = data["frequency"]
    sel = f > 0
    for k, ax in enumerate(axes.ravel()):
        if k >= n:
            ax.axis("off")
            continue
        for p, cat, inside in zip(data["psd"][k], data["category"][k], data["in_envelope"][k]):
            if inside:
                fb, pb = _logmax(f, p)
                ax.loglog(fb, np.where(pb > 0, pb, np.nan), color=CAT_COLOURS.get(cat, "0.5"), lw=0.6, rasterized=True)
        ax.loglog(f[sel], data["bound"][sel], color="red", lw=1.2)
        ax.set_title(stations[k], fontsize=8)
        ax.minorticks_off()
        ax.tick_params(labelsize=6)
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
        f"Kalman check, {_title(run)}: worst actual/predicted = {v['worst_ratio']:.4f} -> "
        f"{'HELD' if v['holds'] else 'BROKEN'}; tropospheric part alone: worst {v['worst_tropo_ratio']:.3f}",
        fontsize=9,
    )
    ax.set_xlabel("predicted variance (m$^2$)")
    ax.set_ylabel("actual variance (m$^2$)")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=6)
    ax2.set_xlabel("tropospheric actual / predicted, per segment and output")
    ax2.set_ylabel("count")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    return fig


def fig_models(runs: list[RunOutputs | RunSummary]) -> Figure:
    """The residual models compared: one bound per model."""
    fig = Figure(figsize=WIDE)
    ax = fig.subplots()
    for r in runs:
        f = r.envelope["frequency"].values
        sel = f > 0
        (line,) = ax.loglog(
            f[sel],
            r.envelope["bound"].values[sel],
            lw=1.4,
            label=f"{r.name}: {100 * r.model['sigma_m']:.2f} cm, {r.model['tau_s'] / 3600:.2f} h",
        )
        ax.loglog(f[sel], r.envelope["envelope"].values[sel], lw=0.6, color=line.get_color(), alpha=0.6)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("two-sided PSD (m$^2$/Hz)")
    ax.set_title("Residual models compared: envelopes (thin) and FOGM bounds (thick)")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def model_table(run: RunOutputs | RunSummary) -> pd.DataFrame:
    m = run.model
    rows = [
        ("model", m["model"]),
        ("sigma (m)", f"{m['sigma_m']:.5f}"),
        ("tau (s)", f"{m['tau_s']:.1f}"),
        ("tau (h)", f"{m['tau_s'] / 3600:.3f}"),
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
        ("driving station / segment", f"{m['driving_station']} / {m['driving_segment']}"),
        ("stations / segments", f"{m['n_stations']} / {m['n_segments']}"),
        ("tropobound version", m["provenance"]["tropobound_version"]),
        ("input", m["provenance"]["input"]),
        ("input SHA-256", m["provenance"]["input_sha256"][:16] + "..."),
    ]
    if "bounds" in m:
        rows.insert(0, ("bounds (Kalman check)", "yes" if m["bounds"] else "NO: " + m["bounds_reason"]))
    return pd.DataFrame(rows, columns=["quantity", "value"])


def classification_table(run: RunOutputs | RunSummary) -> pd.DataFrame:
    return run.segments.groupby("category").size().rename("segments").reset_index()


def faults_table(run: RunOutputs | RunSummary) -> pd.DataFrame:
    f = run.segments[run.segments["category"] == "fault"]
    return f[["station", "start", "end", "step_m", "reason"]].reset_index(drop=True)


def verify_table(run: RunOutputs | RunSummary) -> pd.DataFrame:
    v = run.verify
    rows = [
        ("worst actual/predicted variance", f"{v['worst_ratio']:.6f}"),
        ("held (<= 1 within 1e-9)", "HELD" if v["holds"] else "BROKEN"),
        ("where", ", ".join(f"{k} {w}" for k, w in v["where"].items())),
        ("worst tropospheric-only ratio", f"{v['worst_tropo_ratio']:.4f}"),
        ("segments checked", f"{v['n_segments_checked']} of {v['n_segments_in_envelope']}"),
    ]
    return pd.DataFrame(rows, columns=["check", "result"])


def _table_page(title: str, tables: list[tuple[str, pd.DataFrame]]) -> Figure:
    fig = Figure(figsize=PAGE)
    fig.text(0.06, 0.96, title, fontsize=14, weight="bold", va="top")
    y = 0.92
    for heading, df in tables:
        fig.text(0.06, y, heading, fontsize=10, weight="bold", va="top")
        y -= 0.02
        lines = df.to_string(index=False, max_colwidth=70).splitlines()
        for line in lines:
            fig.text(0.06, y, line, family="monospace", fontsize=6.5, va="top", parse_math=False)
            y -= 0.0125
            if y < 0.04:
                break
        y -= 0.02
    return fig


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return buf.getvalue()


def _pdf(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="pdf", metadata={"CreationDate": None})
    return buf.getvalue()


def _placed_page(png: bytes, size: tuple[float, float], section: str, caption: str) -> bytes:
    """One A4 PDF page: a heading, the figure's image as drawn once for the PNG, and its caption."""
    w, h = size
    page = Figure(figsize=PAGE)
    page.text(0.06, 0.97, section, fontsize=11, weight="bold", va="top")
    frac = min(0.86, 0.88 * h / w * PAGE[0] / PAGE[1])
    ax = page.add_axes([0.04, 0.93 - frac, 0.92, frac])
    ax.imshow(matplotlib.image.imread(io.BytesIO(png), format="png"), interpolation="none")
    ax.axis("off")
    page.text(0.06, 0.91 - frac, caption, fontsize=8, va="top", wrap=True)
    out = _pdf(page)
    return out


def render(fig: Figure, section: str, caption: str) -> tuple[bytes, bytes]:
    """A figure as PNG bytes and as a placed A4 PDF page."""
    png = _png(fig)
    size = tuple(fig.get_size_inches())
    return png, _placed_page(png, size, section, caption)


def render_station_page(kind: str, data: dict, section: str, caption: str) -> tuple[bytes, bytes]:
    """A per-station page (``kind`` "stations" or "station_psds") from :func:`station_page_data`."""
    return render((fig_stations if kind == "stations" else fig_station_psds)(data), section, caption)


_RUN: RunOutputs | None = None  # the run whose station pages forked workers draw
_RENDER = render_station_page


def _station_page_job(kind: str, stations: list[str], section: str, caption: str) -> tuple[bytes, bytes]:
    return _RENDER(kind, station_page_data(_RUN, kind, stations), section, caption)


STATION_CAPTIONS = {
    "stations": "Residuals with segment starts (dashed) and faults (shaded): the paper's Figures 3 and 6.",
    "station_psds": "Each station's segment PSDs, coloured by category, against the fleet bound (red).",
}


def draw_figures(
    run: RunOutputs,
    out_dir: str | Path,
    per_page: int = 8,
    max_station_pages: int | None = None,
    processes: int = 1,
    cache_dir: str | Path | None = None,
) -> list[dict]:
    """Draw a run's figures that do not need the Kalman check: Figure 4, the frontier, the station pages.

    Each figure is written as ``{name}.png`` and as a one-page PDF ``{name}.pdf``
    (heading, image, caption) under ``out_dir``, with ``index.json`` listing them
    in report order and ``margins.csv`` (:func:`station_margins`).

    Parameters
    ----------
    run : RunOutputs
    out_dir : path-like
    per_page : int
        Stations per page of the per-station figures (ordered by margin, closest first).
    max_station_pages : int, optional
        Cap on per-station pages (all stations by default).
    processes : int
        Processes drawing the per-station pages (forked; matplotlib is not thread-safe).
    cache_dir : path-like, optional
        :mod:`tropobound.cache` directory: a page whose data and drawing code
        are unchanged is not drawn again.

    Returns
    -------
    list of dict
        The index: ``name``, ``section``, ``caption``, ``png``, ``pdf`` (file names).
    """
    global _RUN, _RENDER
    from .cache import memoize

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tag = run.name or "fleet"
    head = f"Bound: {_title(run)}"
    index = []

    def write(name: str, section: str, caption: str, png: bytes, pdf: bytes) -> None:
        (out / f"{name}.png").write_bytes(png)
        (out / f"{name}.pdf").write_bytes(pdf)
        index.append({"name": name, "section": section, "caption": caption, "png": f"{name}.png", "pdf": f"{name}.pdf"})

    margins = station_margins(run)
    margins.to_csv(out / MARGINS, index=False)
    for name, fig, caption in (
        (
            f"fig4_{tag}",
            fig_envelope(run),
            "Every segment PSD (grey), the envelope (black) and the FOGM bound (red): the paper's Figure 4.",
        ),
        (f"frontier_{tag}", fig_frontier(run), "The feasible (tau, smallest sigma) frontier and the chosen point."),
    ):
        write(name, head, caption, *render(fig, head, caption))
    order = list(margins["station"])
    pages = [order[i : i + per_page] for i in range(0, len(order), per_page)]
    if max_station_pages is not None:
        pages = pages[:max_station_pages]
    jobs = [(kind, k, group) for k, group in enumerate(pages) for kind in ("stations", "station_psds")]
    section = f"Stations: {_title(run)}"
    args = [(kind, group, section, STATION_CAPTIONS[kind]) for kind, _, group in jobs]
    _RUN, _RENDER = run, memoize(render_station_page, cache_dir)
    try:
        if processes > 1 and len(jobs) > 2:
            with multiprocessing.get_context("fork").Pool(processes) as pool:
                drawn = pool.starmap(_station_page_job, args)
        else:
            drawn = [_station_page_job(*a) for a in args]
    finally:
        _RUN, _RENDER = None, render_station_page
    for (kind, k, _), (png, pdf) in zip(jobs, drawn):
        write(f"{kind}_{tag}_{k:03d}", section, STATION_CAPTIONS[kind], png, pdf)
    (out / INDEX).write_text(json.dumps(index, indent=1))
    return index


def assemble_reports(runs: list[RunSummary], out_dir: str | Path, imu: tuple[dict, Path] | None = None) -> dict:
    """Write ``report.pdf``, ``summary.html`` and ``figures/`` (every PNG) under ``out_dir``.

    Reads only small files: each run's model, segments, Kalman check and the
    figures :func:`draw_figures` wrote; the PDF is their pages merged (pypdf)
    with the table pages and the Kalman figure drawn here. ``imu``, the IMU
    model (``results/imu/model.json``) and the directory
    :func:`draw_imu_figures` wrote, adds the inertial-sensor section.

    Returns
    -------
    dict
        ``pdf``, ``html`` and ``figures`` paths.
    """
    from pypdf import PdfWriter

    out = Path(out_dir)
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    pdf_path, html_path = out / "report.pdf", out / "summary.html"
    writer = PdfWriter()
    figures: list[tuple[str, str, Path]] = []  # (section, caption, png) in report order

    def add(section: str, caption: str, png_path: Path, pdf: bytes) -> None:
        writer.append(io.BytesIO(pdf))
        figures.append((section, caption, png_path))

    def copy(src: Path, d: dict) -> None:
        """A figure drawn earlier (an ``index.json`` entry of ``src``): its PNG copied, its PDF page merged."""
        shutil.copyfile(src / d["png"], figdir / d["png"])
        add(d["section"], d["caption"], figdir / d["png"], (src / d["pdf"]).read_bytes())

    def table_section(title: str, heading: str, pdf_tables: list, html_tables: list) -> None:
        fig = _table_page(title, pdf_tables)
        writer.append(io.BytesIO(_pdf(fig)))
        html_parts.append(f"<h2>{html.escape(heading)}</h2>")
        for h, df in html_tables:
            html_parts.append(f"<h3>{html.escape(h)}</h3>" + df.to_html(index=False, escape=True))

    def add_new(fig: Figure, name: str, section: str, caption: str) -> None:
        png, pdf = render(fig, section, caption)
        (figdir / f"{name}.png").write_bytes(png)
        add(section, caption, figdir / f"{name}.png", pdf)

    html_parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>tropobound report</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse;"
        "font-size:12px}td,th{border:1px solid #ccc;padding:2px 6px}img{max-width:100%}</style></head><body>",
        "<h1>tropobound: PSD-bounding error model report</h1>",
        "<p>Method: Gallon, Joerger &amp; Pervan, NAVIGATION 73 (2026). PSDs are two-sided, m<sup>2</sup>/Hz.</p>",
    ]
    for run in runs:
        head = f"Bound: {_title(run)}"
        tables = [
            ("The model", model_table(run)),
            ("The Kalman check", verify_table(run)),
            ("Segments per category", classification_table(run)),
            ("Faults (excluded from the model)", faults_table(run)),
            ("Stations by margin to the bound, closest first", run.margins.head(25)),
        ]
        table_section(
            f"tropobound report: {_title(run)}",
            head,
            tables,
            tables[:-1] + [("Stations by margin to the bound, closest first", run.margins)],
        )
        for d in [d for d in run.figures if d["section"] == head]:  # Figure 4, the frontier
            copy(run.figdir, d)
        add_new(
            fig_kalman(run),
            f"kalman_{run.name or 'fleet'}",
            head,
            "Predicted against actual error variance "
            "of the example filters for every segment, output and the envelope.",
        )
        for d in [d for d in run.figures if d["section"] != head]:  # the station pages
            copy(run.figdir, d)
    if imu is not None:
        imu_model, imu_dir = imu[0], Path(imu[1])
        tables = imu_tables(imu_model)
        table_section("tropobound report: inertial sensors", "Inertial sensors (Section 5.2)", tables, tables)
        for d in json.loads((imu_dir / INDEX).read_text()):
            copy(imu_dir, d)
    if runs:
        m0 = runs[0].model
        add_new(
            fig_window(m0["window_T1_s"], m0["window_T2_s"]),
            "window",
            "Method",
            "The Langel window (Eq. 11-12) with the chosen T1 and T2: the paper's Figure 2.",
        )
    if len(runs) > 1:
        add_new(
            fig_models(runs),
            "models",
            "Residual models compared",
            "One bound per residual model (e.g. MOPS and GPT2w, Section 5.1.2).",
        )
    writer.add_metadata({"/Title": "tropobound PSD-bounding report"})
    with open(pdf_path, "wb") as fh:
        writer.write(fh)
    section = None
    for sec, cap, path in figures:
        if sec != section:
            html_parts.append(f"<h2>{html.escape(sec)}</h2>")
            section = sec
        html_parts.append(
            f"<figure><img src='{_img(path)}' alt='{html.escape(path.stem)}'>"
            f"<figcaption>{html.escape(cap)}</figcaption></figure>"
        )
    html_parts.append("</body></html>")
    html_path.write_text("\n".join(html_parts))
    return {"pdf": pdf_path, "html": html_path, "figures": [p for _, _, p in figures]}


def _img(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode()


def build_reports(
    runs: list[RunOutputs],
    out_dir: str | Path,
    per_page: int = 8,
    max_station_pages: int | None = None,
    processes: int = 1,
    cache_dir: str | Path | None = None,
) -> dict:
    """:func:`draw_figures` for every run (under ``out_dir/pages_{name}``), then :func:`assemble_reports`."""
    out = Path(out_dir)
    summaries = []
    for run in runs:
        d = out / f"pages_{run.name or 'fleet'}"
        index = draw_figures(run, d, per_page, max_station_pages, processes, cache_dir)
        summaries.append(
            RunSummary(
                name=run.name,
                model=run.model,
                envelope=run.envelope,
                segments=run.segments,
                verify=run.verify,
                verify_summary=run.verify_summary,
                margins=read_table(d / MARGINS),
                figures=index,
                figdir=d,
            )
        )
    return assemble_reports(summaries, out)


# --- inertial sensors (Section 5.2) -------------------------------------------------------------------------


@dataclass
class ImuOutputs:
    """What the IMU section shows: the model, the envelope, every recording's spectra, the datasheet."""

    model: dict
    envelope: xr.Dataset
    spectra: list  # xarray.Dataset per recording (tropobound.imu.spectra)
    feasible: pd.DataFrame


def load_imu(prefix: str | Path, spectra_files: list) -> ImuOutputs:
    p = Path(prefix)
    return ImuOutputs(
        model=json.loads((p / "model.json").read_text()),
        envelope=xr.load_dataset(p / "envelope.nc", engine="netcdf4"),
        spectra=[xr.load_dataset(s, engine="netcdf4") for s in spectra_files],
        feasible=pd.read_csv(p / "feasible.csv"),
    )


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
        ax.tick_params(labelsize=6)
        ax.grid(True, which="both", lw=0.2)
    axes[0].legend(fontsize=6)
    fig.supxlabel(xlabel, fontsize=8)
    fig.supylabel(ylabel, fontsize=8)
    fig.tight_layout()
    return fig


def fig_imu_psd(imu: ImuOutputs) -> Figure:
    """The paper's Figure 5 per channel: every recording's PSD (grey), the datasheet (black), the bound (red)."""
    from .imu import composite_model, spec_for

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
                f, spec_for(imu.model["datasheet"], e["kind"]).sampled_psd(f, dt), color="k", lw=1.0, label="datasheet"
            )
        ax.loglog(f, composite_model(e).sampled_psd(f, dt), color="red", lw=1.4, label="bound (Eq. 26)")

    return _imu_panels(
        imu,
        draw,
        "frequency (Hz)",
        "two-sided PSD (unit$^2$/Hz); grey: recordings",
        title=lambda c, e: f"{c} ({e['units']}): margin {e['min_margin_db']:.2g} dB",
    )


def fig_imu_allan(imu: ImuOutputs) -> Figure:
    """Allan deviation of every recording (grey), of the datasheet model (black) and of the bound (red)."""
    from .allan import model_avar
    from .imu import composite_model, spec_for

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
                label="datasheet",
            )
        ax.loglog(T, np.sqrt(model_avar(composite_model(e), T)), color="red", lw=1.4, label="bound")

    return _imu_panels(imu, draw, "averaging time (s)", "Allan deviation (unit)")


def fig_imu_feasible(imu: ImuOutputs) -> Figure:
    """The feasible set: for each tau_G, the tightest bound's objective, per channel."""
    fig = Figure(figsize=WIDE)
    ax = fig.subplots()
    for c, d in imu.feasible.groupby("channel", sort=False):
        (line,) = ax.semilogx(d["tau_g_s"], d["objective"], lw=1.0, label=str(c))
        best = d.loc[d["objective"].idxmin()]
        ax.plot(best["tau_g_s"], best["objective"], "o", color=line.get_color())
    ax.set_xlabel("FOGM correlation time tau_G (s)")
    ax.set_ylabel("mean ratio bound / envelope (objective)")
    ax.set_title("Feasible white + FOGM + random-walk bounds: one linear program per tau_G (dots: chosen)")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def imu_tables(model: dict) -> list[tuple[str, pd.DataFrame]]:
    rows, cmp = [], []
    for c, e in model["channels"].items():
        du = e["datasheet_units"]
        rw, fo, rr = (
            ("arw_deg_per_sqrt_h", "sigma_G_deg_per_h", "rrw_deg_per_h_per_sqrt_h")
            if e["kind"] == "gyro"
            else ("vrw_m_per_s_per_sqrt_h", "sigma_G_mg", "rrw_m_per_s2_per_sqrt_h")
        )
        rows.append(
            {
                "channel": c,
                "units": e["units"],
                "N0 (2x level)": f"{e['N0']:.4g}",
                "sigma_G": f"{e['sigma_G']:.4g}",
                "tau_G (s)": f"{e['tau_G_s']:.4g}",
                "K": f"{e['K']:.4g}",
                "margin (dB)": f"{e['min_margin_db']:.2g}",
                "bias repeat.": "" if e["bias_repeatability"] is None else f"{e['bias_repeatability']:.3g}",
            }
        )
        cmp.append(
            {
                "channel": c,
                rw: f"{du[rw]:.4g}",
                fo: f"{du[fo]:.4g}",
                rr: f"{du[rr]:.4g}",
                "bound/datasheet PSD": ""
                if "bound_over_datasheet" not in e
                else f"{e['bound_over_datasheet']['min']:.3g} to {e['bound_over_datasheet']['max']:.3g}",
                "datasheet below data": ""
                if "datasheet_below_envelope_fraction" not in e
                else f"{100 * e['datasheet_below_envelope_fraction']:.0f} % of bins",
            }
        )
    head = pd.DataFrame(
        [
            ("recordings", ", ".join(model["recordings"])),
            ("sample interval (s)", f"{model['sample_interval_s']:g}"),
            ("frequency band (Hz)", f"{model['frequency_band_hz'][0]:.3g} to {model['frequency_band_hz'][1]:.4g}"),
            ("PSD", f"{model['psd_convention']}, {model.get('psd_method', '')}"),
            ("objective", model["objective"]),
            ("datasheet", str(model.get("datasheet") or "none")),
        ],
        columns=["quantity", "value"],
    )
    return [
        ("The IMU model", head),
        ("Bound per channel (SI: rad/s, m/s2; N0 is Table 1's)", pd.DataFrame(rows)),
        ("In datasheet units, against the datasheet", pd.DataFrame(cmp)),
    ]


def draw_imu_figures(imu: ImuOutputs, out_dir: str | Path) -> list[dict]:
    """The IMU section's figures (PNG + placed PDF page) and ``index.json``, like :func:`draw_figures`."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    index = []
    sec = "Inertial sensors (Section 5.2)"
    for name, fig, cap in (
        (
            "imu_psd",
            fig_imu_psd(imu),
            "Every recording's PSD (grey, log-bin means after the turn-on bias is "
            "removed), the envelope of their upper confidence limits (dashed, what the bound clears), the "
            "datasheet (black) and the white + FOGM + random-walk bound (red): the paper's Figure 5.",
        ),
        (
            "imu_allan",
            fig_imu_allan(imu),
            "Allan deviation of every recording (grey), of the datasheet model (black) and of the bound (red).",
        ),
        (
            "imu_feasible",
            fig_imu_feasible(imu),
            "The feasible set: for each tau_G, the objective of the tightest "
            "bound (one linear program each); every point of it bounds the data.",
        ),
    ):
        png, pdf = render(fig, sec, cap)
        (out / f"{name}.png").write_bytes(png)
        (out / f"{name}.pdf").write_bytes(pdf)
        index.append({"name": name, "section": sec, "caption": cap, "png": f"{name}.png", "pdf": f"{name}.pdf"})
    (out / INDEX).write_text(json.dumps(index, indent=1))
    return index
