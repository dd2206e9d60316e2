"""The standalone HTML report: one file that opens offline, navigable, with interactive figures and tables.

Libraries, chosen for a page that must work with no network and stay one file:

- Jinja2 lays the page out from ``templates/summary.html.j2`` with autoescaping, so no
  text from the data (a station id, a reason) becomes markup;
- plotly draws the figures one wants to zoom and hover (Figure 4's envelope and bound, the
  frontier, the station map); its JavaScript is embedded once;
- itables (DataTables) makes every table sortable, searchable and paged; its bundle is
  embedded once (offline mode) and cell text is escaped.

The PNG figures (every segment PSD in grey, the station pages) are embedded as data URIs.
"""

from __future__ import annotations

import base64
import datetime as _dt
import re
from dataclasses import dataclass, field
from html import escape
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = [
    "Block",
    "Section",
    "Card",
    "anchor",
    "table_block",
    "figure_block",
    "plot_block",
    "plot_html",
    "envelope_plot",
    "frontier_plot",
    "station_map",
    "group_map",
    "render_html",
    "PLOTLY_JS",
]


@dataclass
class Block:
    """One item of a section: a ``table``, a ``plot`` (interactive) or a ``figure`` (an image)."""

    kind: str
    title: str
    caption: str = ""
    html: str = ""  # a table's or plot's markup, made by itables or plotly from escaped data
    src: str = ""  # a figure's data URI
    anchor: str = ""  # an id for the table of contents ("" for none)


@dataclass
class Section:
    """One section of the HTML page: its anchor ``id``, its title and its blocks in order."""

    id: str
    title: str
    blocks: list[Block] = field(default_factory=list)


@dataclass
class Card:
    """The one-screen summary of a run: its model, the Kalman check's verdict and Figure 4."""

    title: str
    section: str
    model: str
    holds: bool
    check: str
    coverage: str
    plot: str = ""
    plot_caption: str = ""
    check_name: str = "Kalman check"
    verdicts: tuple[str, str] = ("HELD", "BROKEN")  # the words for holds and not


def anchor(*parts: str) -> str:
    """Return an HTML id from text: lower case letters, digits and ``-`` only."""
    return re.sub(r"[^a-z0-9]+", "-", "-".join(parts).lower()).strip("-") or "section"


def table_block(title: str, df: pd.DataFrame, anchor_id: str = "") -> Block:
    """Return a sortable, filterable table (itables, offline; its cells escaped)."""
    from itables import to_html_datatable

    html = to_html_datatable(
        df.reset_index(drop=True),
        connected=False,
        showIndex=False,
        allow_html=False,
        pageLength=25 if len(df) > 25 else -1,
        lengthMenu=[10, 25, 100, -1],
        classes="display compact",
        display_logo_when_loading=False,
        text_in_header_can_be_selected=False,  # a click anywhere on a column's header sorts by it
    )
    return Block("table", title, html=html, anchor=anchor_id)


def figure_block(title: str, caption: str, png: Path, anchor_id: str = "", src: str | None = None) -> Block:
    """Return a drawn figure: ``src``, its path relative to the page, or else the PNG embedded as a data URI."""
    if src is None:
        src = "data:image/png;base64," + base64.b64encode(Path(png).read_bytes()).decode()
    return Block("figure", title, caption, src=src, anchor=anchor_id)


#: Where a page's plotly.js is written, relative to the page (:func:`render_html` with ``assets``).
PLOTLY_JS = "assets/plotly.min.js"


def plot_block(title: str, caption: str, fig, anchor_id: str = "") -> Block:
    """Return an interactive plotly figure (its JavaScript is in the page's head)."""
    return Block("plot", title, caption, html=plot_html(fig), anchor=anchor_id)


def plot_html(fig) -> str:
    """Return a plotly figure's markup for the page (no JavaScript: the page's head holds it once)."""
    return fig.to_html(full_html=False, include_plotlyjs=False, config={"displaylogo": False, "responsive": True})


def envelope_plot(envelope, title: str):
    """Figure 4 to zoom: the envelope (Eq. 19) and the bound against frequency, log-log.

    Hovering an envelope point names the station and segment that set it. ``envelope`` as ``results/envelope.nc``.
    """
    import plotly.graph_objects as go

    f = envelope["frequency"].values
    keep = f > 0
    who = [
        f"{s} segment {int(g)}"
        for s, g in zip(envelope["envelope_station"].values, envelope["envelope_segment"].values)
    ]
    fig = go.Figure()
    psd = "%{x:.4g} Hz<br>%{y:.4g} m²/Hz"
    for name, var, colour, text, hover in (
        ("envelope (Eq. 19)", "envelope", "black", np.asarray(who)[keep], psd + "<br>set by %{text}<extra></extra>"),
        ("bound", "bound", "red", None, psd + "<extra>bound</extra>"),
    ):
        fig.add_trace(
            go.Scatter(
                x=f[keep],
                y=envelope[var].values[keep],
                name=name,
                mode="lines",
                line={"color": colour},
                text=text,
                hovertemplate=hover,
            )
        )
    if "unstable_envelope" in envelope:
        fu, eu = envelope["unstable_frequency"].values, envelope["unstable_envelope"].values
        ok = np.isfinite(eu) & (eu > 0)
        if ok.any():
            fig.add_trace(
                go.Scatter(
                    x=fu[ok],
                    y=eu[ok],
                    name="unstable segments' periodograms",
                    mode="markers",
                    marker={"color": "orange"},
                )
            )
    fig.update_layout(
        title=title,
        xaxis={"type": "log", "title": "frequency (Hz)"},
        yaxis={"type": "log", "title": "PSD (m²/Hz, two-sided)"},
        height=480,
        margin={"l": 60, "r": 20, "t": 50, "b": 50},
        legend={"x": 0.01, "y": 0.01},
    )
    return fig


def frontier_plot(frontier: pd.DataFrame, title: str):
    """Return the (tau, sigma) frontier with the chosen point, to hover."""
    import plotly.graph_objects as go

    fig = go.Figure()
    fig.add_trace(
        go.Scatter(
            x=frontier["tau_s"] / 3600,
            y=frontier["sigma_m"],
            mode="lines",
            name="tightest bound per tau",
            hovertemplate="tau %{x:.3g} h<br>sigma %{y:.4g} m<extra></extra>",
        )
    )
    chosen = frontier[frontier["chosen"].astype(bool)]
    fig.add_trace(
        go.Scatter(
            x=chosen["tau_s"] / 3600,
            y=chosen["sigma_m"],
            mode="markers",
            name="chosen",
            marker={"size": 12, "color": "red"},
        )
    )
    fig.update_layout(
        title=title,
        xaxis={"type": "log", "title": "FOGM correlation time tau (h)"},
        yaxis={"title": "sigma (m)"},
        height=420,
        margin={"l": 60, "r": 20, "t": 50, "b": 50},
    )
    return fig


def _fitted_axes(lon: pd.Series, lat: pd.Series) -> dict:
    """Map axes fitted to the stations (5 % and at least 1 deg of padding), equal degrees on both."""
    out = {}
    for name, v, title in (("xaxis", lon, "longitude (deg)"), ("yaxis", lat, "latitude (deg)")):
        lo, hi = (float(v.min()), float(v.max())) if len(v) else (-1.0, 1.0)
        pad = max(1.0, 0.05 * (hi - lo))
        out[name] = {"title": title, "range": [lo - pad, hi + pad], "constrain": "domain"}
    out["yaxis"]["scaleanchor"] = "x"
    return out


def station_map(margins: pd.DataFrame, title: str):
    """Return the stations at their positions, coloured by their smallest margin to the bound.

    No base map: the page works offline.
    """
    import plotly.graph_objects as go

    m = margins[np.isfinite(margins["lat"]) & np.isfinite(margins["lon"])]
    fig = go.Figure(
        go.Scatter(
            x=m["lon"],
            y=m["lat"],
            mode="markers",
            text=m["station"].astype(str),
            marker={
                "color": m["min_margin_db"].clip(upper=20),
                "colorscale": "Viridis",
                "colorbar": {"title": "margin (dB)"},
                "size": 9,
            },
            hovertemplate="%{text}<br>lat %{y:.3f}, lon %{x:.3f}<br>margin %{marker.color:.2f} dB<extra></extra>",
        )
    )
    fig.update_layout(
        title=title, height=480, margin={"l": 60, "r": 20, "t": 50, "b": 50}, **_fitted_axes(m["lon"], m["lat"])
    )
    return fig


def group_map(positions: pd.DataFrame, groups: list[dict], title: str):
    """Return the stations at their positions, one colour per group (``groups.json`` rows after the global one)."""
    import plotly.graph_objects as go

    fig = go.Figure()
    for g in groups[1:]:
        m = positions[positions["station"].isin(g["stations"])]
        name = escape(str(g["name"])).replace("%", "&#37;")  # a column's value: plotly reads tags and %{..}
        fig.add_trace(
            go.Scatter(
                x=m["lon"],
                y=m["lat"],
                mode="markers",
                name=name,
                text=m["station"].astype(str),
                hovertemplate="%{text}<br>lat %{y:.3f}, lon %{x:.3f}<extra>" + name + "</extra>",
            )
        )
    fig.update_layout(
        title=title,
        height=480,
        margin={"l": 60, "r": 20, "t": 50, "b": 50},
        **_fitted_axes(positions["lon"], positions["lat"]),
    )
    return fig


def render_html(cards: list[Card], sections: list[Section], assets: Path | None = None) -> str:
    """Return the page: the summary cards first, then every section, with a table of contents.

    ``assets``: the page's directory, where plotly.js is written once (:data:`PLOTLY_JS`) for the page to
    load from a file beside it (offline, and shared by the pages of one directory); None: inlined.
    """
    import plotly.offline
    from itables import options
    from itables.javascript import generate_init_offline_itables_html
    from jinja2 import Environment, PackageLoader, select_autoescape

    from tropobound import __version__

    env = Environment(loader=PackageLoader("tropobound.report", "templates"), autoescape=select_autoescape(["j2"]))
    if assets is not None:
        (Path(assets) / PLOTLY_JS).parent.mkdir(parents=True, exist_ok=True)
        (Path(assets) / PLOTLY_JS).write_text(plotly.offline.get_plotlyjs())
    return env.get_template("summary.html.j2").render(
        cards=cards,
        sections=sections,
        plotly_src=PLOTLY_JS if assets is not None else "",
        plotly_js="" if assets is not None else plotly.offline.get_plotlyjs(),
        itables_init=generate_init_offline_itables_html(options.dt_bundle),
        generated=_dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        version=__version__,
    )
