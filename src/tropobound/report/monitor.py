"""The monitor's HTML page (``results/monitor/monitor.html``).

The verdict, a map, each exceeding station's PSD against the deployed bound, and the tables
(:mod:`tropobound.stages.monitor` makes the numbers).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from tropobound.noise.models import model_from_components
from tropobound.report.html import Card, Section, plot_block, render_html, station_map, table_block

__all__ = ["MAX_STATION_PLOTS", "station_psd_plot", "monitor_page"]

#: Exceeding stations drawn one by one (the worst first); the table lists them all.
MAX_STATION_PLOTS = 24


def station_psd_plot(ds: xr.Dataset, model: dict, rows: pd.DataFrame):
    """One station's judged segment PSDs (log-log) against the deployed model's sampled PSD."""
    import plotly.graph_objects as go

    f = ds["frequency"].values
    keep = f > 0
    dt = float(ds.attrs["sample_interval_s"])
    bound = model_from_components(model["components"]).sampled_psd(f, dt)
    fig = go.Figure()
    for k, verdict in zip(rows["segment"], rows["verdict"]):
        if verdict not in ("exceeds", "within"):
            continue
        psd = ds["psd"].sel(segment=int(k)).values
        fig.add_trace(
            go.Scatter(
                x=f[keep],
                y=psd[keep],
                mode="lines",
                name=f"segment {int(k)} ({verdict})",
                line={"color": "firebrick" if verdict == "exceeds" else "grey"},
            )
        )
    fig.add_trace(go.Scatter(x=f[keep], y=bound[keep], mode="lines", name="deployed bound", line={"color": "black"}))
    fig.update_layout(
        title=f"{ds['station'].values}: segment PSDs (Eq. 13) and the deployed bound",
        xaxis={"type": "log", "title": "frequency (Hz)"},
        yaxis={"type": "log", "title": "PSD (m²/Hz, two-sided)"},
        height=420,
        margin={"l": 60, "r": 20, "t": 50, "b": 50},
    )
    return fig


def _map_rows(segments: pd.DataFrame, positions: pd.DataFrame) -> pd.DataFrame:
    """Per station: its largest lower-limit excess (dB, as "margin" = -excess) at its position."""
    worst = segments.groupby("station")["lower_excess_db"].max()
    out = positions.set_index("station").join(worst, how="inner").reset_index()
    out["min_margin_db"] = -out["lower_excess_db"].fillna(-np.inf)
    return out


def monitor_page(
    segments: pd.DataFrame,
    summary: dict,
    model: dict,
    stations: Mapping[str, xr.Dataset],
    positions: pd.DataFrame,
    assets: Path | None = None,
) -> str:
    """Return the page's HTML (one offline file; every text from the data escaped by the template).

    Parameters
    ----------
    segments : pandas.DataFrame
        :func:`~tropobound.stages.monitor.monitor_segments`.
    summary : dict
        :func:`~tropobound.stages.monitor.monitor_summary`.
    model : dict
        The deployed model record.
    stations : mapping of station id to xarray.Dataset
        The PSD datasets of the exceeding stations to draw.
    positions : pandas.DataFrame
        ``station, lat, lon`` (degrees).
    assets : pathlib.Path, optional
        The page's directory, to load plotly.js from beside it (:func:`~tropobound.report.html.render_html`).
    """
    by = summary["segments_by_verdict"]
    n_exc = len(summary["exceeding_stations"])
    card = Card(
        title="Monitor of a deployed bound",
        section="monitor-verdict",
        model=f"{model.get('model', 'fogm')}: sigma {100 * model['sigma_m']:.2f} cm, tau {model['tau_s'] / 3600:.2f} h",
        holds=bool(summary["passed"]),
        check=f"{n_exc} of {summary['n_stations']} stations exceed; " + ", ".join(f"{v} {by[v]}" for v in by),
        coverage=summary["statement"],
        check_name="Monitor",
        verdicts=("PASSED", "EXCEEDED"),
    )
    worst = (
        segments[segments["verdict"] == "exceeds"].sort_values("lower_excess_db", ascending=False)["station"].unique()
    )
    plots = [
        plot_block(
            f"Station {s}",
            "segments judged against the deployed bound",
            station_psd_plot(stations[s], model, segments[segments["station"] == s]),
        )
        for s in worst[:MAX_STATION_PLOTS]
        if s in stations
    ]
    shown = segments.assign(start=segments["start"].astype(str), end=segments["end"].astype(str))
    sections = [
        Section(
            "monitor-verdict",
            "Verdict",
            [
                table_block("Exceeding segments", shown[shown["verdict"] == "exceeds"], "exceedances"),
                plot_block(
                    "Stations",
                    "colour: the margin of each station's worst lower confidence limit to the bound "
                    "(dB; negative exceeds)",
                    station_map(_map_rows(segments, positions), "Monitored stations"),
                ),
            ],
        ),
        Section("monitor-stations", "Exceeding stations", plots),
        Section("monitor-segments", "Every segment", [table_block("Segments and verdicts", shown, "segments")]),
    ]
    return render_html([card], sections, assets=assets)
