"""Reports an integrity engineer can sign off: PDF and standalone HTML built from a run's outputs.

Figures are matplotlib (Agg), sized for print; every figure is written as a
PNG (for the HTML page and Snakemake's report) and placed on a PDF page. Text
from the data (station names, attributes, paths) is escaped in HTML.
"""

from __future__ import annotations

import base64
import html
import json
import multiprocessing
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.backends.backend_pdf import PdfPages  # noqa: E402

from .window import langel  # noqa: E402

__all__ = ["RunOutputs", "load_run", "station_margins", "build_reports"]

PAGE = (8.27, 11.69)  # A4 portrait, inches
WIDE = (8.27, 5.2)
CAT_COLOURS = {"wss": "#4c72b0", "slow": "#55a868", "unstable": "#8172b2", "fault": "#c44e52", "unclassified": "#999999"}


@dataclass
class RunOutputs:
    """Everything a report shows of one run (one residual set, one bound)."""

    name: str
    model: dict
    envelope: xr.Dataset
    frontier: pd.DataFrame
    segments: pd.DataFrame
    verify: dict
    verify_summary: pd.DataFrame
    residuals: xr.Dataset
    psd: dict  # station -> xarray.Dataset of its segment PSDs


def load_run(name: str, prefix: str | Path) -> RunOutputs:
    """Read a run's outputs from ``prefix`` (e.g. ``results/`` or ``results/gpt2w/``)."""
    p = Path(prefix)
    segs = pd.read_csv(p / "segments.csv")
    psd = {s: xr.load_dataset(p / "psd" / f"{s}.nc", engine="netcdf4") for s in sorted(segs["station"].unique())}
    return RunOutputs(
        name=name,
        model=json.loads((p / "model" / "fleet_model.json").read_text()),
        envelope=xr.load_dataset(p / "envelope.nc", engine="netcdf4"),
        frontier=pd.read_csv(p / "model" / "frontier.csv"),
        segments=segs,
        verify=json.loads((p / "verify" / "verify.json").read_text()),
        verify_summary=pd.read_csv(p / "verify" / "summary.csv"),
        residuals=xr.load_dataset(p / "data" / "residuals.nc", engine="netcdf4"),
        psd=psd,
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
        rows.append({"station": s, "min_margin_db": float(m[k, j]), "at_hz": float(f[j]),
                     "segment": int(ds["segment"].values[keep][k])})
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


def _title(run: RunOutputs) -> str:
    return f"run '{run.name}'" if run.name else "fleet run"


def fig_envelope(run: RunOutputs) -> plt.Figure:
    """The paper's Figure 4: every segment PSD in grey, the envelope, the bound in red."""
    fig, ax = plt.subplots(figsize=WIDE)
    f = run.envelope["frequency"].values
    sel = f > 0
    for ds in run.psd.values():
        keep = ds["in_envelope"].values.astype(bool)
        if keep.any():
            fb, pb = _logmax(f, ds["psd"].values[keep])
            ax.loglog(fb, np.where(pb > 0, pb, np.nan).T, color="0.75", lw=0.4, zorder=1, rasterized=True)
    ax.loglog(f[sel], run.envelope["envelope"].values[sel], color="k", lw=1.0, label="envelope (Eq. 19)", zorder=2)
    m = run.model
    ax.loglog(f[sel], run.envelope["bound"].values[sel], color="red", lw=1.6, zorder=3,
              label=f"FOGM bound: sigma = {100 * m['sigma_m']:.2f} cm, tau = {m['tau_s'] / 3600:.2f} h")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("two-sided PSD (m$^2$/Hz)")
    ax.set_title(f"Segment PSDs and the bound, {_title(run)} ({m['n_segments']} segments, {m['n_stations']} stations)")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return fig


def fig_frontier(run: RunOutputs) -> plt.Figure:
    fig, ax = plt.subplots(figsize=WIDE)
    fr = run.frontier
    ax.semilogx(fr["tau_s"] / 3600, 100 * fr["sigma_m"], color="k", lw=1.2, label="smallest bounding sigma")
    c = fr[fr["chosen"]]
    ax.plot(c["tau_s"] / 3600, 100 * c["sigma_m"], "o", color="red", ms=7,
            label=f"chosen ({run.model['tau_criterion']}): {100 * c['sigma_m'].iloc[0]:.2f} cm, "
                  f"{c['tau_s'].iloc[0] / 3600:.2f} h")
    ax.set_xlabel("FOGM correlation time tau (h)")
    ax.set_ylabel("smallest bounding sigma (cm)")
    ax.set_title(f"Feasible (tau, sigma) frontier, {_title(run)}")
    ax.set_ylim(0, min(100 * fr["sigma_m"].max(), 5 * 100 * c["sigma_m"].iloc[0]))
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_window(T1: float, T2: float) -> plt.Figure:
    """The paper's Figure 2: the Langel window with the chosen T1 and T2."""
    fig, ax = plt.subplots(figsize=(8.27, 3.6))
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


def fig_stations(run: RunOutputs, stations: list[str]) -> plt.Figure:
    """Time series with segment boundaries and faults shaded (the paper's Figures 3 and 6)."""
    fig, axes = plt.subplots(len(stations), 1, figsize=PAGE, squeeze=False)
    t = run.residuals["time"].values
    idx = {str(s): i for i, s in enumerate(run.residuals["station"].values)}
    for ax, s in zip(axes[:, 0], stations):
        tt, yy = _minmax(t, run.residuals["residual"].values[idx[s]])
        ax.plot(tt, 100 * yy, color="k", lw=0.3, rasterized=True)
        for _, seg in run.segments[run.segments["station"] == s].iterrows():
            a, b = np.datetime64(seg["start"]), np.datetime64(seg["end"])
            if seg["category"] == "fault":
                ax.axvspan(a, b, color=CAT_COLOURS["fault"], alpha=0.35, lw=0)
            else:
                ax.axvline(a, color="red", ls="--", lw=0.8)
                ax.axvspan(a, b, color=CAT_COLOURS.get(seg["category"], "0.9"), alpha=0.08, lw=0)
        cats = run.segments[run.segments["station"] == s]["category"].value_counts().to_dict()
        ax.set_title(f"{s}: " + ", ".join(f"{n} {c}" for c, n in cats.items()), fontsize=8, loc="left")
        ax.set_ylabel("cm", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[-1, 0].set_xlabel("time (UTC); dashed: segment starts; red shading: faults (excluded)")
    fig.subplots_adjust(left=0.08, right=0.98, top=0.97, bottom=0.05, hspace=0.55)  # no tight_layout: one draw
    return fig


def fig_station_psds(run: RunOutputs, stations: list[str]) -> plt.Figure:
    """Each station's segment PSDs against the fleet bound."""
    n = len(stations)
    cols = 2
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=PAGE, squeeze=False)
    f = run.envelope["frequency"].values
    sel = f > 0
    for k, ax in enumerate(axes.ravel()):
        if k >= n:
            ax.axis("off")
            continue
        ds = run.psd[stations[k]]
        for p, cat, inside in zip(ds["psd"].values, ds["category"].values, ds["in_envelope"].values):
            if inside:
                fb, pb = _logmax(f, p)
                ax.loglog(fb, np.where(pb > 0, pb, np.nan), color=CAT_COLOURS.get(str(cat), "0.5"), lw=0.6,
                          rasterized=True)
        ax.loglog(f[sel], run.envelope["bound"].values[sel], color="red", lw=1.2)
        ax.set_title(stations[k], fontsize=8)
        ax.minorticks_off()
        ax.tick_params(labelsize=6)
        ax.grid(True, which="both", lw=0.2)
    fig.supxlabel("frequency (Hz)", fontsize=8)
    fig.supylabel("two-sided PSD (m$^2$/Hz); red: fleet bound", fontsize=8)
    fig.subplots_adjust(left=0.1, right=0.98, top=0.97, bottom=0.06, hspace=0.45, wspace=0.25)
    return fig


def fig_kalman(run: RunOutputs) -> plt.Figure:
    """Predicted against actual variance for every station, segment and output, and the tropospheric part alone."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=WIDE)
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
    fig.suptitle(f"Kalman check, {_title(run)}: worst actual/predicted = {v['worst_ratio']:.4f} -> "
                 f"{'HELD' if v['holds'] else 'BROKEN'}; tropospheric part alone: worst {v['worst_tropo_ratio']:.3f}",
                 fontsize=9)
    ax.set_xlabel("predicted variance (m$^2$)")
    ax.set_ylabel("actual variance (m$^2$)")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=6)
    ax2.set_xlabel("tropospheric actual / predicted, per segment and output")
    ax2.set_ylabel("count")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    return fig


def fig_models(runs: list[RunOutputs]) -> plt.Figure:
    """The residual models compared: one bound per model."""
    fig, ax = plt.subplots(figsize=WIDE)
    for r in runs:
        f = r.envelope["frequency"].values
        sel = f > 0
        line, = ax.loglog(f[sel], r.envelope["bound"].values[sel], lw=1.4,
                          label=f"{r.name}: {100 * r.model['sigma_m']:.2f} cm, {r.model['tau_s'] / 3600:.2f} h")
        ax.loglog(f[sel], r.envelope["envelope"].values[sel], lw=0.6, color=line.get_color(), alpha=0.6)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("two-sided PSD (m$^2$/Hz)")
    ax.set_title("Residual models compared: envelopes (thin) and FOGM bounds (thick)")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def model_table(run: RunOutputs) -> pd.DataFrame:
    m = run.model
    rows = [
        ("model", m["model"]), ("sigma (m)", f"{m['sigma_m']:.5f}"), ("tau (s)", f"{m['tau_s']:.1f}"),
        ("tau (h)", f"{m['tau_s'] / 3600:.3f}"), ("tau criterion", m["tau_criterion"]),
        ("window T1 (s)", f"{m['window_T1_s']:g}"), ("window T2 (s)", f"{m['window_T2_s']:g}"),
        ("sample interval (s)", f"{m['sample_interval_s']:g}"),
        ("discrete phi", f"{m['phi']:.8f}"), ("discrete q (m2)", f"{m['q_m2']:.6e}"),
        ("PSD convention", m["psd_convention"]), ("estimator", m["estimator"]),
        ("frequency band (Hz)", f"{m['frequency_band_hz'][0]:g} to {m['frequency_band_hz'][1]:.6g}"),
        ("smallest margin (dB)", f"{m['min_margin_db']:.3g} at {m['min_margin_frequency_hz']:.4g} Hz"),
        ("driving station / segment", f"{m['driving_station']} / {m['driving_segment']}"),
        ("stations / segments", f"{m['n_stations']} / {m['n_segments']}"),
        ("tropobound version", m["provenance"]["tropobound_version"]),
        ("input", m["provenance"]["input"]), ("input SHA-256", m["provenance"]["input_sha256"][:16] + "..."),
    ]
    return pd.DataFrame(rows, columns=["quantity", "value"])


def classification_table(run: RunOutputs) -> pd.DataFrame:
    return run.segments.groupby("category").size().rename("segments").reset_index()


def faults_table(run: RunOutputs) -> pd.DataFrame:
    f = run.segments[run.segments["category"] == "fault"]
    return f[["station", "start", "end", "step_m", "reason"]].reset_index(drop=True)


def verify_table(run: RunOutputs) -> pd.DataFrame:
    v = run.verify
    rows = [("worst actual/predicted variance", f"{v['worst_ratio']:.6f}"),
            ("held (<= 1 within 1e-9)", "HELD" if v["holds"] else "BROKEN"),
            ("where", ", ".join(f"{k} {w}" for k, w in v["where"].items())),
            ("worst tropospheric-only ratio", f"{v['worst_tropo_ratio']:.4f}"),
            ("segments checked", f"{v['n_segments_checked']} of {v['n_segments_in_envelope']}")]
    return pd.DataFrame(rows, columns=["check", "result"])


def _table_page(title: str, tables: list[tuple[str, pd.DataFrame]]) -> plt.Figure:
    fig = plt.figure(figsize=PAGE)
    fig.text(0.06, 0.96, title, fontsize=14, weight="bold", va="top")
    y = 0.92
    for heading, df in tables:
        fig.text(0.06, y, heading, fontsize=10, weight="bold", va="top")
        y -= 0.02
        lines = df.to_string(index=False, max_colwidth=70).splitlines()
        for line in lines:
            fig.text(0.06, y, line, family="monospace", fontsize=6.5, va="top")
            y -= 0.0125
            if y < 0.04:
                break
        y -= 0.02
    return fig


def _img(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode()


_RUN: RunOutputs | None = None  # the run whose station pages forked workers draw


def _draw_station_page(kind: str, stations: list[str], path: str) -> None:
    fig = (fig_stations if kind == "stations" else fig_station_psds)(_RUN, stations)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def build_reports(runs: list[RunOutputs], out_dir: str | Path, per_page: int = 8,
                  max_station_pages: int | None = None, processes: int = 1) -> dict:
    """Write ``report.pdf``, ``summary.html`` and the figures (PNG) under ``out_dir``.

    Parameters
    ----------
    runs : list of RunOutputs
        One per bound (several when residual models are compared).
    out_dir : path-like
    per_page : int
        Stations per page of the per-station figures (ordered by margin, closest first).
    max_station_pages : int, optional
        Cap on per-station pages per run (all stations by default).
    processes : int
        Processes drawing the per-station pages (forked; matplotlib is not
        thread-safe).

    Returns
    -------
    dict
        ``pdf``, ``html`` and ``figures`` paths.
    """
    out = Path(out_dir)
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    figures: list[tuple[str, str, Path]] = []  # (section, caption, path)
    pdf_path, html_path = out / "report.pdf", out / "summary.html"

    def save(fig: plt.Figure, name: str, section: str, caption: str, pdf: PdfPages) -> None:
        # Drawn once: the PNG is the figure, and the PDF page shows that image under a text heading.
        path = figdir / f"{name}.png"
        fig.savefig(path, dpi=100)
        w, h = fig.get_size_inches()
        plt.close(fig)
        place(path, (w, h), section, caption, pdf)

    def place(path: Path, size: tuple, section: str, caption: str, pdf: PdfPages) -> None:
        w, h = size
        page = plt.figure(figsize=PAGE)
        page.text(0.06, 0.97, section, fontsize=11, weight="bold", va="top")
        frac = min(0.86, 0.88 * h / w * PAGE[0] / PAGE[1])
        ax = page.add_axes([0.04, 0.93 - frac, 0.92, frac])
        ax.imshow(plt.imread(path), interpolation="none")
        ax.axis("off")
        page.text(0.06, 0.91 - frac, caption, fontsize=8, va="top", wrap=True)
        pdf.savefig(page)
        plt.close(page)
        figures.append((section, caption, path))

    html_parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>tropobound report</title>",
                  "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse;"
                  "font-size:12px}td,th{border:1px solid #ccc;padding:2px 6px}img{max-width:100%}</style></head><body>",
                  "<h1>tropobound: PSD-bounding error model report</h1>",
                  "<p>Method: Gallon, Joerger &amp; Pervan, NAVIGATION 73 (2026). PSDs are two-sided, m<sup>2</sup>/Hz.</p>"]
    with PdfPages(pdf_path) as pdf:
        for run in runs:
            margins = station_margins(run)
            head = f"Bound: {_title(run)}"
            tables = [("The model", model_table(run)), ("The Kalman check", verify_table(run)),
                      ("Segments per category", classification_table(run)),
                      ("Faults (excluded from the model)", faults_table(run)),
                      ("Stations by margin to the bound, closest first", margins.head(25))]
            fig = _table_page(f"tropobound report: {_title(run)}", tables)
            pdf.savefig(fig)
            plt.close(fig)
            tag = run.name or "fleet"
            html_parts.append(f"<h2>{html.escape(head)}</h2>")
            for heading, df in tables[:-1] + [("Stations by margin to the bound, closest first", margins)]:
                html_parts.append(f"<h3>{html.escape(heading)}</h3>" + df.to_html(index=False, escape=True))
            save(fig_envelope(run), f"fig4_{tag}", head, "Every segment PSD (grey), the envelope (black) and the "
                 "FOGM bound (red): the paper's Figure 4.", pdf)
            save(fig_frontier(run), f"frontier_{tag}", head, "The feasible (tau, smallest sigma) frontier and "
                 "the chosen point.", pdf)
            save(fig_kalman(run), f"kalman_{tag}", head, "Predicted against actual error variance of the example "
                 "filters for every segment, output and the envelope.", pdf)
            order = list(margins["station"])
            pages = [order[i : i + per_page] for i in range(0, len(order), per_page)]
            if max_station_pages is not None:
                pages = pages[:max_station_pages]
            # the per-station pages are most of the drawing: drawn in parallel processes
            jobs = [(kind, k, group) for k, group in enumerate(pages) for kind in ("stations", "station_psds")]
            global _RUN
            _RUN = run
            names = [str(figdir / f"{kind}_{tag}_{k:03d}.png") for kind, k, _ in jobs]
            if processes > 1 and len(jobs) > 2:
                ctx = multiprocessing.get_context("fork")
                with ctx.Pool(processes) as pool:
                    pool.starmap(_draw_station_page, [(kind, group, n) for (kind, _, group), n in zip(jobs, names)])
            else:
                for (kind, _, group), n in zip(jobs, names):
                    _draw_station_page(kind, group, n)
            for (kind, _, _), n in zip(jobs, names):
                cap = ("Residuals with segment starts (dashed) and faults (shaded): the paper's Figures 3 and 6."
                       if kind == "stations" else
                       "Each station's segment PSDs, coloured by category, against the fleet bound (red).")
                place(Path(n), PAGE, f"Stations: {_title(run)}", cap, pdf)
        m0 = runs[0].model
        save(fig_window(m0["window_T1_s"], m0["window_T2_s"]), "window", "Method",
             "The Langel window (Eq. 11-12) with the chosen T1 and T2: the paper's Figure 2.", pdf)
        if len(runs) > 1:
            save(fig_models(runs), "models", "Residual models compared",
                 "One bound per residual model (e.g. MOPS and GPT2w, Section 5.1.2).", pdf)
        info = pdf.infodict()
        info["Title"] = "tropobound PSD-bounding report"
    section = None
    for sec, cap, path in figures:
        if sec != section:
            html_parts.append(f"<h2>{html.escape(sec)}</h2>")
            section = sec
        html_parts.append(f"<figure><img src='{_img(path)}' alt='{html.escape(path.stem)}'>"
                          f"<figcaption>{html.escape(cap)}</figcaption></figure>")
    html_parts.append("</body></html>")
    html_path.write_text("\n".join(html_parts))
    return {"pdf": pdf_path, "html": html_path, "figures": [p for _, _, p in figures]}
