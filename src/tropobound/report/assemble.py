"""The report's assembly: figure directories, the PDF and the standalone HTML page."""

from __future__ import annotations

import dataclasses
import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure

from tropobound.io.files import read_table
from tropobound.report.figures import (
    envelope_of,
    fig_coverage,
    fig_groups,
    fig_imu_allan,
    fig_imu_feasible,
    fig_imu_psd,
    fig_kalman,
    fig_models,
    fig_tail,
    fig_window,
    fleet_figure_data,
    run_title,
    station_page_data,
)
from tropobound.report.html import (
    Card,
    Section,
    anchor,
    envelope_plot,
    figure_block,
    frontier_plot,
    group_map,
    plot_block,
    plot_html,
    render_html,
    station_map,
    table_block,
)
from tropobound.report.load import INDEX, MARGINS, ImuOutputs, RunOutputs, RunSummary
from tropobound.report.render import FigureItem, TableItem, build_pdf, render, render_page
from tropobound.report.tables import (
    BOUND_NAMES,
    classification_table,
    comparison_table,
    conservatism_table,
    coverage_statement,
    criteria_table,
    exports_table,
    faults_table,
    groups_table,
    held_out_table,
    human_headers,
    imu_tables,
    model_table,
    price_table,
    ranked_title,
    station_margins,
    unranked_title,
    verify_table,
)
from tropobound.stages.parallel import fan_out

__all__ = [
    "stations_to_draw",
    "draw_figures",
    "assemble_reports",
    "build_reports",
    "draw_imu_figures",
    "STATION_CAPTIONS",
    "FIGURE_INDEX",
    "FIGURE_KINDS",
    "figure_kind",
    "figure_labels",
    "figure_category",
]


def _page_job(job: tuple[str, dict, str | Path | None]) -> tuple[bytes, bytes]:
    """One page ``(kind, data, cache_dir)``, drawn (or read back from the cache) from its own data (in a worker)."""
    from tropobound.cache import memoize

    kind, data, cache_dir = job
    return memoize(render_page, cache_dir)(kind, data)


#: What each figure of the report's ``figures/`` shows (name, kind, run, stations), for Snakemake's report.
FIGURE_INDEX = "figures.json"

#: Figure kind -> (the Snakemake report's category, what the figure shows).
FIGURE_KINDS = {
    "envelope": ("Bound", "Figure 4: segment PSDs, envelope and bound"),
    "frontier": ("Bound", "the (tau, sigma) frontier"),
    "overview": ("Fleet", "fleet overview and station map"),
    "kalman": ("Kalman check", "predicted against actual variance"),
    "coverage": ("Held-out coverage", "margin of each envelope-setting unit held out"),
    "tail": ("Held-out coverage", "the tail of the held-out scores: mean excess and QQ plot"),
    "stations": ("Stations", "residuals, segments and faults"),
    "station_psds": ("Stations", "segment PSDs against the bound"),
    "window": ("Method", "Figure 2: the Langel window"),
    "models": ("Method", "residual models compared"),
    "groups": ("Bound", "the bounds per group"),
    "imu_psd": ("Inertial sensors", "Figure 5: PSDs, datasheet and bound"),
    "imu_allan": ("Inertial sensors", "Allan deviations"),
    "imu_feasible": ("Inertial sensors", "the feasible set of bounds"),
}

_NAME_PREFIX = {"fig4": "envelope"}


def figure_kind(name: str) -> str:
    """Return the kind (:data:`FIGURE_KINDS`) of a figure by its name.

    Names as :func:`draw_figures` and :func:`assemble_reports` give them (``fig4_fleet``, ``station_psds_mops_003``,
    ``window``, ...).
    """
    for kind in sorted(FIGURE_KINDS, key=len, reverse=True):
        if name == kind or name.startswith(kind + "_"):
            return kind
    head = name.split("_", 1)[0]
    if head in _NAME_PREFIX:
        return _NAME_PREFIX[head]
    raise ValueError(f"figure {name!r} is of no known kind")


def figure_labels(figdir: str | Path, name: str) -> dict[str, str]:
    """Snakemake report labels of figure ``name`` (its file stem) of ``figdir``.

    What it shows, the run, and the stations on it (``FIGURE_INDEX``, written by :func:`assemble_reports`).
    """
    rec = {r["name"]: r for r in json.loads((Path(figdir) / FIGURE_INDEX).read_text())}[name]
    kind = rec["kind"]
    stations = rec.get("stations") or []
    return {
        "figure": FIGURE_KINDS[kind][1],
        "run": rec.get("run") or "all runs",
        "stations": ", ".join(stations) if stations else "-",
    }


def figure_category(name: str) -> str:
    """Return the Snakemake report category of figure ``name``."""
    return FIGURE_KINDS[figure_kind(name)][0]


STATION_CAPTIONS = {
    "stations": "Residuals with segment starts (dashed) and faults (shaded): the paper's Figures 3 and 6.",
    "station_psds": "Each station's segment PSDs, coloured by category, against the fleet bound (red).",
}


def stations_to_draw(margins, segments, closest: int | None) -> list[str]:
    """Return the stations that get pages: the ``closest`` to the bound, and any with a fault or an unstable segment.

    In the order of ``margins`` (closest first); ``closest=None`` draws every station.
    """
    order = [str(s) for s in margins["station"]]
    if closest is None:
        return order
    flagged = set(segments.loc[segments["category"].isin(["fault", "unstable"]), "station"].astype(str))
    keep = set(order[: max(int(closest), 0)]) | flagged
    return [s for s in order if s in keep]


def draw_figures(
    run: RunOutputs,
    out_dir: str | Path,
    per_page: int = 8,
    max_station_pages: int | None = None,
    processes: int | None = 1,
    cache_dir: str | Path | None = None,
    closest: int | None = None,
) -> list[dict]:
    """Draw a run's figures that do not need the Kalman check: Figure 4, the frontier, the overview, station pages.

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
    processes : int or None
        Processes drawing the pages, the fleet's and the stations' (forked; matplotlib is not thread-safe);
        None: as many as the CPUs this process may run on (``os.sched_getaffinity``: a cluster job's allocation).
    cache_dir : path-like, optional
        :mod:`tropobound.cache` directory: a page whose data and drawing code
        are unchanged is not drawn again.
    closest : int, optional
        Pages only for this many stations closest to the bound, plus every
        station with a fault or an unstable segment (:func:`stations_to_draw`);
        default every station. All stations stay in ``margins.csv`` and the
        report's table.

    Returns
    -------
    list of dict
        The index: ``name``, ``section``, ``caption``, ``png``, ``pdf`` (file names).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tag = run.name or "fleet"
    margins = _margins_with_positions(run)
    margins.to_csv(out / MARGINS, index=False)
    head, section = f"Bound: {run_title(run)}", f"Stations: {run_title(run)}"
    pages = [(name, head, caption, kind, data, ()) for name, kind, caption, data in _fleet_pages(run, margins, tag)]
    order = stations_to_draw(margins, run.segments, closest)
    if hasattr(run.psd, "subset"):  # PSDs read on access: read the drawn stations' once, bundle by bundle
        run = dataclasses.replace(run, psd=run.psd.subset(order))
    groups = [order[i : i + per_page] for i in range(0, len(order), per_page)][:max_station_pages]
    for k, group in enumerate(groups):
        for kind in ("stations", "station_psds"):
            # each page carries only its own data (a few stations' series and PSDs), not the run
            data = station_page_data(run, kind, group)
            pages.append((f"{kind}_{tag}_{k:03d}", section, STATION_CAPTIONS[kind], kind, data, group))
    # the fleet's pages and the stations' in one pool
    jobs = [(kind, data, cache_dir) for _, _, _, kind, data, _ in pages]
    drawn = fan_out(_page_job, jobs, processes, processes=True)  # matplotlib is not thread-safe
    index: list[dict] = []
    for (name, heading, caption, kind, _, group), (png, pdf) in zip(pages, drawn):
        _write_figure(out, index, tag, name, heading, caption, png, pdf, kind=kind, stations=group)
    (out / INDEX).write_text(json.dumps(index, indent=1))
    return index


def _write_figure(
    out: Path,
    index: list,
    tag: str,
    name: str,
    section: str,
    caption: str,
    png: bytes,
    pdf: bytes,
    kind: str,
    stations=(),
) -> None:
    """One drawn figure as ``{name}.png`` and ``{name}.pdf`` under ``out``, and its entry in ``index``."""
    (out / f"{name}.png").write_bytes(png)
    (out / f"{name}.pdf").write_bytes(pdf)
    index.append(
        {
            "name": name,
            "section": section,
            "caption": caption,
            "png": f"{name}.png",
            "pdf": f"{name}.pdf",
            "kind": kind,
            "run": tag,
            "stations": list(stations),
        }
    )


def _margins_with_positions(run: RunOutputs) -> pd.DataFrame:
    """:func:`station_margins`, with each station's ``lat`` and ``lon`` when the run has its residuals."""
    margins = station_margins(run)
    if getattr(run, "residuals", None) is not None and "lat" in run.residuals:
        r = run.residuals
        pos = pd.DataFrame({"lat": r["lat"].values, "lon": r["lon"].values}, index=r["station"].values.astype(str))
        margins = margins.join(pos, on="station")
    return margins


def _fleet_pages(run: RunOutputs, margins: pd.DataFrame, tag: str) -> list[tuple[str, str, str, dict]]:
    """Figure 4, the frontier and the overview: name, kind, caption and the data each is drawn from."""
    fig4 = fleet_figure_data(run, "envelope", margins)
    grey = (
        "Every segment PSD (grey)"
        if fig4["every"] == 1
        else f"One in {fig4['every']} of the {fig4['n_curves']} segment PSDs (grey, a systematic sample in fleet order)"
    )
    return [
        (
            f"fig4_{tag}",
            "envelope",
            f"{grey}, the envelope of {envelope_of(run.model)} (black) and the "
            f"{BOUND_NAMES[run.model['model']]} bound (red): the paper's Figure 4.",
            fig4,
        ),
        (
            f"frontier_{tag}",
            "frontier",
            "The tightest bound per FOGM correlation time (the frontier) and the chosen point.",
            fleet_figure_data(run, "frontier", margins),
        ),
        (
            f"overview_{tag}",
            "overview",
            "The fleet at a glance: segment standard deviations and correlation times, each station's smallest "
            "margin to the bound, and the stations on a map coloured by that margin.",
            fleet_figure_data(run, "overview", margins),
        ),
    ]


#: The figures :meth:`_Report.render_pending` draws, by index (forked workers inherit the list).
_PENDING: list[Callable[[], Figure]] = []


def _render_pending(i: int) -> tuple[bytes, bytes]:
    return render(_PENDING[i]())


class _Report:
    """The report being assembled: the PDF's items, the HTML page's sections and every PNG, in report order."""

    def __init__(self, out: Path) -> None:
        self.out, self.figdir = out, out / "figures"
        self.figdir.mkdir(parents=True, exist_ok=True)
        self.pdf_items: list[TableItem | FigureItem] = []
        self.figures: list[Path] = []
        self.records: list[dict] = []  # what each figure shows, for Snakemake's report (FIGURE_INDEX)
        self.sections: dict[str, Section] = {}  # by title
        self.pending: list[tuple[Callable[[], Figure], Path, FigureItem]] = []  # drawn by render_pending

    def html_section(self, title: str) -> Section:
        """Return the HTML page's section of this title, opened at its first use."""
        if title not in self.sections:
            self.sections[title] = Section(anchor(title), title)
        return self.sections[title]

    def add(self, section: str, caption: str, png_path: Path, pdf: bytes, kind: str, run: str, stations=()) -> None:
        """Add a figure already under ``figures/``: its PDF page, its HTML block (loading the PNG beside it)."""
        self.figures.append(png_path)
        self.records.append({"name": png_path.stem, "kind": kind, "run": run, "stations": list(stations)})
        title = FIGURE_KINDS[kind][1] + (f": {', '.join(stations)}" if stations else "")
        self.pdf_items.append(FigureItem(section, caption, pdf, bookmark=title))
        rel = png_path.relative_to(self.out).as_posix()
        block = figure_block(title, caption, png_path, anchor(section, png_path.stem), rel)
        self.html_section(section).blocks.append(block)

    def copy(self, src: Path, d: dict) -> None:
        """Add a figure drawn earlier (an ``index.json`` entry of ``src``): its PNG copied, its PDF page merged."""
        shutil.copyfile(src / d["png"], self.figdir / d["png"])
        kind = d.get("kind") or figure_kind(d["name"])
        pdf = (src / d["pdf"]).read_bytes()
        self.add(d["section"], d["caption"], self.figdir / d["png"], pdf, kind, d.get("run", ""), d.get("stations", ()))

    def add_new(
        self, draw: Callable[[], Figure], name: str, section: str, caption: str, kind: str, run: str = ""
    ) -> None:
        """Add a figure drawn here, in its place; :meth:`render_pending` draws it and writes it under ``figures/``."""
        png = self.figdir / f"{name}.png"
        self.add(section, caption, png, b"", kind, run)
        self.pending.append((draw, png, self.pdf_items[-1]))

    def render_pending(self, processes: int | None = 1) -> None:
        """Draw the figures :meth:`add_new` placed, in ``processes`` forked processes: PNG written, PDF page set."""
        global _PENDING
        _PENDING = [draw for draw, _, _ in self.pending]
        try:
            drawn = fan_out(_render_pending, range(len(_PENDING)), processes, processes=True)
        finally:
            _PENDING = []
        for (_, png_path, item), (png, pdf) in zip(self.pending, drawn):
            png_path.write_bytes(png)
            item.pdf = pdf
        self.pending = []

    def table_section(self, title: str, heading: str, pdf_tables: list, html_tables: list) -> None:
        """Tables under ``heading``: ``pdf_tables`` on the PDF's pages, ``html_tables`` on the page."""
        self.pdf_items.append(TableItem(heading, title, [(h, human_headers(df)) for h, df in pdf_tables]))
        sec = self.html_section(heading)
        for h, df in html_tables:
            sec.blocks.append(table_block(h, human_headers(df), anchor(heading, unranked_title(h))))


def assemble_reports(
    runs: list[RunSummary], out_dir: str | Path, imu: tuple[dict, Path] | None = None, processes: int | None = 1
) -> dict:
    """Write ``report.pdf``, ``summary.html`` and ``figures/`` (every PNG) under ``out_dir``.

    Reads only small files: each run's model, segments, Kalman check and the
    figures :func:`draw_figures` wrote; the PDF is their pages merged (pypdf)
    with the table pages and the Kalman figure drawn here. ``imu``, the IMU
    model (``results/imu/model.json``) and the directory
    :func:`draw_imu_figures` wrote, adds the inertial-sensor section. The figures drawn here (the Kalman
    check, the held-out coverage, the method's) are drawn in ``processes`` processes (None: one per CPU this
    process may run on).

    Returns
    -------
    dict
        ``pdf``, ``html`` and ``figures`` paths.
    """
    out = Path(out_dir)
    rep = _Report(out)
    cards = [_run_section(rep, run) for run in runs]
    if imu is not None:
        imu_model, imu_dir = imu[0], Path(imu[1])
        tables = imu_tables(imu_model)
        rep.table_section("tropobound report: inertial sensors", "Inertial sensors (Section 5.2)", tables, tables)
        for d in json.loads((imu_dir / INDEX).read_text()):
            rep.copy(imu_dir, d)
    _method_figures(rep, runs)
    rep.render_pending(processes)
    pdf_path, html_path = out / "report.pdf", out / "summary.html"
    build_pdf(rep.pdf_items, pdf_path)
    html_path.write_text(render_html(cards, list(rep.sections.values()), assets=out))
    (rep.figdir / FIGURE_INDEX).write_text(json.dumps(rep.records, indent=1))
    return {"pdf": pdf_path, "html": html_path, "figures": rep.figures}


def _run_section(rep: _Report, run: RunSummary) -> Card:
    """One run's part of the report: its interactive plots, tables, figures and station pages; its card."""
    head = f"Bound: {run_title(run)}"
    tag = run.name or "fleet"
    sec = rep.html_section(head)
    sec.blocks += _run_plots(run, head)
    tables = _run_tables(run)
    ranked = [
        *(
            [("Stations by bias: what the zero-mean model leaves to a bias budget", run.bias, 15)]
            if run.bias is not None
            else []
        ),
        ("Stations by margin to the bound, closest first", run.margins, 25),
    ]
    rep.table_section(
        f"tropobound report: {run_title(run)}",
        head,
        tables + [(ranked_title(t, len(df), n), df.head(n)) for t, df, n in ranked],
        tables + [(ranked_title(t, len(df)), df) for t, df, _ in ranked],
    )
    for d in [d for d in run.figures if d["section"] == head]:  # Figure 4, the frontier
        rep.copy(run.figdir, d)
    rep.add_new(
        lambda: fig_kalman(run),
        f"kalman_{tag}",
        head,
        "Predicted against actual error variance of the example filters for every segment, output and the envelope.",
        "kalman",
        tag,
    )
    if run.coverage and run.coverage["units_setting_envelope"]:
        rep.add_new(lambda: fig_coverage(run), f"coverage_{tag}", head, COVERAGE_CAPTION, "coverage", tag)
    if run.coverage and run.coverage.get("tail"):
        rep.add_new(lambda: fig_tail(run), f"tail_{tag}", head, TAIL_CAPTION, "tail", tag)
    if run.groups:
        _add_groups(rep, run)
    for d in [d for d in run.figures if d["section"] != head]:  # the station pages
        rep.copy(run.figdir, d)
    return _card(run, head)


#: The tail diagnostics' caption.
TAIL_CAPTION = (
    "The tail that sets the lift: left, the mean excess of the held-out units' corrected scores over each "
    "threshold (a generalized Pareto tail has it linear beyond the threshold, falling for a bounded one); "
    "right, the excesses over the threshold against the fitted GPD's quantiles. The lift is the requested "
    "quantile's largest value in the joint confidence region of the tail's shape and scale (model/coverage.json)."
)

#: The held-out coverage figure's caption.
COVERAGE_CAPTION = (
    "Held-out coverage: for each station (or station-year) that sets the envelope somewhere, the margin "
    "of the bound refitted without it over its envelope, per frequency. Below 0 dB it exceeds that bound; "
    "the dashed line is what the offered (lifted) model covers. Every other unit is scored against the "
    "fleet bound itself (model/coverage_units.csv)."
)


def _run_plots(run: RunSummary, head: str) -> list:
    """Return the run's interactive plots: the frontier and the station map, where the run has them."""
    blocks = []
    if run.frontier is not None:
        blocks.append(
            plot_block(
                "The (tau, sigma) frontier, interactive",
                "The tightest bound per FOGM correlation time and the chosen point; hover for values.",
                frontier_plot(run.frontier, f"Frontier, {run_title(run)}"),
                anchor(head, "frontier-plot"),
            )
        )
    if {"lat", "lon"} <= set(run.margins.columns):
        blocks.append(
            plot_block(
                "Station map",
                "Each station at its position, coloured by its smallest margin to the bound (dB; capped at 20).",
                station_map(run.margins, f"Stations by margin, {run_title(run)}"),
                anchor(head, "map"),
            )
        )
    return blocks


def _run_tables(run: RunSummary) -> list[tuple[str, pd.DataFrame]]:
    """Return the run's tables (all rows in both the PDF and the page), before the ranked station tables."""
    coverage = (
        [
            ("The price of each level: the bound's sigma from the same held-out units", price_table(run.model)),
            ("What each conservative step costs in sigma", conservatism_table(run.model)),
            ("The tau criteria compared: the user's filter's predicted variance", criteria_table(run.model)),
            (
                "Held-out coverage: the units that set the envelope, against the bound refitted without them",
                held_out_table(run.coverage["setting_units"]),
            ),
        ]
        if run.coverage
        else []
    )
    comparison = (
        [("The example filters under each candidate bound (* the run's model)", comparison_table(run))]
        if run.comparison is not None
        else []
    )
    exports = (
        [
            (
                "The bound in the form your filter reads (model/exports/): each form still a bound",
                exports_table(run.exports, run.verify),
            )
        ]
        if run.exports
        else []
    )
    return [
        ("The model", model_table(run)),
        ("The Kalman check", verify_table(run)),
        *comparison,
        *exports,
        *coverage,
        ("Segments per category", classification_table(run)),
        ("Faults (excluded from the model)", faults_table(run)),
    ]


def _method_figures(rep: _Report, runs: list[RunSummary]) -> None:
    """Add the Langel window of the first run (Figure 2) and, for several runs, the bounds compared."""
    if runs:
        m0 = runs[0].model
        rep.add_new(
            lambda: fig_window(m0["window_T1_s"], m0["window_T2_s"]),
            "window",
            "Method",
            "The Langel window (Eq. 11-12) with the chosen T1 and T2: the paper's Figure 2.",
            "window",
        )
    if len(runs) > 1:
        rep.add_new(
            lambda: fig_models(runs),
            "models",
            "Residual models compared",
            "One bound per residual model (e.g. MOPS and GPT2w, Section 5.1.2).",
            "models",
        )


def _add_groups(rep: _Report, run: RunSummary) -> None:
    """Add the run's bounds per group: their table, one figure of all the bounds and (station groups) a map."""
    title = f"Bounds per group: {run_title(run)}"
    excluded = run.groups[0].get("season_pieces_excluded")
    note = f" ({excluded} season pieces shorter than a segment's minimum length excluded)" if excluded else ""
    table = groups_table(run.groups)
    rep.table_section(
        f"tropobound report: {title}",
        title,
        [(f"The bounds per group{note}", table)],
        [(f"The bounds per group{note}", table)],
    )
    caption = (
        "Each group's calibrated bound (sampled PSD) against the global one; a group offered the global "
        "bound (too few units for the level) has no line of its own."
    )
    rep.add_new(lambda: fig_groups(run), f"groups_{run.name or 'fleet'}", title, caption, "groups", run.name or "fleet")
    if run.groups[1].get("held_out") != "station_season" and {"lat", "lon"} <= set(run.margins.columns):
        rep.html_section(title).blocks.append(
            plot_block(
                "Groups on the map",
                "Each station at its position, coloured by its group.",
                group_map(run.margins, run.groups, f"Groups, {run_title(run)}"),
                anchor(title, "map"),
            )
        )


def _card(run: RunSummary, head: str) -> Card:
    """Return the run's one-screen summary: its model, the Kalman check's verdict, Figure 4 to zoom."""
    m, v = run.model, run.verify
    return Card(
        title=run_title(run),
        section=anchor(head),
        model=f"{BOUND_NAMES[m['model']]} bound: sigma {m['sigma_m']:.4f} m, tau {m['tau_s'] / 3600:.2f} h",
        holds=bool(v["holds"]),
        check=f"worst actual/predicted variance {v['worst_ratio']:.4f}",
        coverage=coverage_statement(m),
        plot=plot_html(envelope_plot(run.envelope, f"Envelope and bound, {run_title(run)}")),
        plot_caption="The paper's Figure 4, interactive: the envelope over every non-fault segment of every station "
        "(Eq. 19, black; hover for the station and segment that set it) and the bound (red). Zoom with the mouse.",
    )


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
                comparison=run.comparison,
            )
        )
    return assemble_reports(summaries, out)


def draw_imu_figures(imu: ImuOutputs, out_dir: str | Path) -> list[dict]:
    """Return the IMU section's figures (PNG + placed PDF page) and ``index.json``, like :func:`draw_figures`."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    index = []
    sec = "Inertial sensors (Section 5.2)"
    sheet = imu.model.get("datasheet")
    named = f"the {sheet} datasheet (black)" if sheet else "no datasheet (none named: imu.datasheet)"
    for name, fig, cap in (
        (
            "imu_psd",
            fig_imu_psd(imu),
            "Every recording's PSD (grey, log-bin means after the turn-on bias is "
            "removed), the envelope of their upper confidence limits (dashed, what the bound clears), "
            f"{named} and the white + FOGM + random-walk bound (red): the paper's Figure 5.",
        ),
        (
            "imu_allan",
            fig_imu_allan(imu),
            f"Allan deviation of every recording (grey), of {named} and of the bound (red).",
        ),
        (
            "imu_feasible",
            fig_imu_feasible(imu),
            "The feasible set: for each tau_G, the objective of the tightest "
            "bound (one linear program each); every point of it bounds the data.",
        ),
    ):
        png, pdf = render(fig)
        (out / f"{name}.png").write_bytes(png)
        (out / f"{name}.pdf").write_bytes(pdf)
        index.append(
            {"name": name, "section": sec, "caption": cap, "png": f"{name}.png", "pdf": f"{name}.pdf", "kind": name}
        )
    (out / INDEX).write_text(json.dumps(index, indent=1))
    return index
