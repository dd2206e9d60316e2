"""Figures to PNG and vector PDF; the PDF report's A4 pages: tables, figures packed with captions, bookmarks.

Libraries: matplotlib draws each figure once, as a PNG (the HTML page) and as a
one-page vector PDF; reportlab sets the tables (real, selectable tables that
break across pages) and the headings and captions; pikepdf places each vector
figure on its A4 page as a form XObject (scaled, not rasterised, its content
stream not parsed again); pypdf joins the pages and writes the bookmarks.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from xml.sax.saxutils import escape

import pandas as pd
from matplotlib.figure import Figure

from tropobound.report.figures import PAGE_FIGURES

__all__ = [
    "png_bytes",
    "pdf_bytes",
    "render",
    "render_page",
    "TableItem",
    "FigureItem",
    "build_pdf",
]

POINTS = 72.0  # PDF points per inch
MARGIN = 0.5 * POINTS
HEADING = 0.45 * POINTS  # room for a page's section heading
CAPTION = 0.55 * POINTS  # room under each figure for its caption
SHRINK = 0.7  # a figure may shrink to this fraction of the text width to share a page


def png_bytes(fig: Figure, dpi: int = 100) -> bytes:
    """Render ``fig`` as PNG bytes at ``dpi``."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


#: Resolution of the traces a figure rasterises inside its vector PDF (dense series and PSDs), dots per inch:
#: at 150 a 0.3-point line is still resolved, and the page costs half the time it does at 300.
RASTER_DPI = 150


def pdf_bytes(fig: Figure) -> bytes:
    """Render ``fig`` as PDF bytes (no creation date, so that the bytes depend on the figure only).

    Text, axes and the bound stay vector; the artists drawn ``rasterized=True``
    are embedded at :data:`RASTER_DPI`.
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="pdf", dpi=RASTER_DPI, metadata={"CreationDate": None})
    return buf.getvalue()


def render(fig: Figure) -> tuple[bytes, bytes]:
    """Render a figure as PNG bytes (for the HTML page) and as a one-page vector PDF.

    The PDF is placed, with its heading and caption, by :func:`build_pdf`.
    """
    return png_bytes(fig), pdf_bytes(fig)


def render_page(kind: str, data: dict) -> tuple[bytes, bytes]:
    """Return a figure of :data:`~tropobound.report.figures.PAGE_FIGURES` drawn from its data (PNG, vector PDF)."""
    return render(PAGE_FIGURES[kind](data))


@dataclass
class TableItem:
    """A section's tables: ``(heading, DataFrame)`` pairs under a title."""

    section: str
    title: str
    tables: list[tuple[str, pd.DataFrame]]


@dataclass
class FigureItem:
    """One vector figure (a one-page PDF) with its caption, in a section; ``bookmark`` names it."""

    section: str
    caption: str
    pdf: bytes
    bookmark: str = ""


def _styles():
    from reportlab.lib.styles import getSampleStyleSheet

    s = getSampleStyleSheet()
    s["BodyText"].fontSize, s["BodyText"].leading = 7.5, 9
    return s


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _tables_pdf(item: TableItem) -> tuple[bytes, list[tuple[str, int]]]:
    """Return the tables as A4 pages (reportlab), and the page (0-based, within them) each table starts on."""
    from reportlab.lib import colors
    from reportlab.lib.pagesizes import A4
    from reportlab.platypus import Paragraph, SimpleDocTemplate, Spacer, Table, TableStyle
    from reportlab.platypus.flowables import Flowable

    styles = _styles()
    starts: list[tuple[str, int]] = []

    class Mark(Flowable):
        """Records the page a table starts on."""

        def __init__(self, name: str):
            super().__init__()
            self.name = name

        def wrap(self, *_):
            return 0, 0

        def draw(self):
            starts.append((self.name, self.canv.getPageNumber() - 1))

    def para(text: str, style: str = "BodyText") -> Paragraph:
        return Paragraph(escape(text), styles[style])

    story = [para(item.title, "Heading1")]
    width = A4[0] - 2 * MARGIN
    for heading, df in item.tables:
        story += [Mark(heading), para(heading, "Heading3")]
        if not df.columns.size:
            continue
        rows = [[para(str(c)) for c in df.columns]] + [[para(_cell(v)) for v in r] for r in df.itertuples(index=False)]
        t = Table(rows, repeatRows=1, colWidths=[width / df.columns.size] * df.columns.size, hAlign="LEFT")
        t.setStyle(
            TableStyle(
                [
                    ("BACKGROUND", (0, 0), (-1, 0), colors.HexColor("#dde6f0")),
                    ("GRID", (0, 0), (-1, -1), 0.25, colors.grey),
                    ("VALIGN", (0, 0), (-1, -1), "TOP"),
                    ("TOPPADDING", (0, 0), (-1, -1), 1),
                    ("BOTTOMPADDING", (0, 0), (-1, -1), 1),
                ]
            )
        )
        story += [t, Spacer(1, 8)]
    buf = io.BytesIO()
    doc = SimpleDocTemplate(
        buf, pagesize=A4, leftMargin=MARGIN, rightMargin=MARGIN, topMargin=MARGIN, bottomMargin=MARGIN
    )
    doc.build(story)
    return buf.getvalue(), starts


def _text_page(heading: str, captions: list[tuple[float, float, str]]) -> bytes:
    """Return an A4 page with a heading and captions (x, y from the bottom in points, text), for the figures."""
    from reportlab.lib.pagesizes import A4
    from reportlab.pdfgen.canvas import Canvas
    from reportlab.platypus import Frame, Paragraph

    styles = _styles()
    buf = io.BytesIO()
    c = Canvas(buf, pagesize=A4)
    c.setFont("Helvetica-Bold", 11)
    c.drawString(MARGIN, A4[1] - MARGIN - 11, heading)
    for x, y, text in captions:
        Frame(x, y - CAPTION, A4[0] - 2 * MARGIN, CAPTION, showBoundary=0, leftPadding=0, topPadding=2).addFromList(
            [Paragraph(escape(text), styles["BodyText"])], c
        )
    c.showPage()
    c.save()
    return buf.getvalue()


def _figure_pages(items: list[FigureItem], writer):
    """Pack the figures of one section top to bottom on A4 pages added to ``writer``.

    Each is scaled to the text width (and the page) and placed as a form
    XObject (pikepdf's overlay: vector, its content not parsed again); yields
    ``(page index, [items on it])``.
    """
    import pikepdf
    from reportlab.lib.pagesizes import A4

    width, height = A4  # the text page's size, which the figures are placed on
    usable = width - 2 * MARGIN
    pages: list[list[tuple[FigureItem, object, float, float]]] = [[]]
    y = height - MARGIN - HEADING
    for it in items:
        fig = pikepdf.Pdf.open(io.BytesIO(it.pdf))
        w, h = (float(v) for v in fig.pages[0].mediabox[2:])
        s = min(usable / w, (height - 2 * MARGIN - HEADING - CAPTION) / h)
        room = (y - CAPTION - MARGIN) / h  # the scale that fits what is left of the page
        if pages[-1] and room < s:
            if room >= SHRINK * s:  # a little smaller rather than half a page empty
                s = room
            else:
                pages.append([])
                y = height - MARGIN - HEADING
        pages[-1].append((it, fig, s, y - s * h))
        y -= s * h + CAPTION
    for placed in pages:
        if not placed:
            continue
        captions = [(MARGIN, bottom, it.caption) for it, _fig, _s, bottom in placed]
        with pikepdf.Pdf.open(io.BytesIO(_text_page(placed[0][0].section, captions))) as text:
            for _item, fig, s, bottom in placed:
                w, h = (float(v) * s for v in fig.pages[0].mediabox[2:])
                x = MARGIN + (usable - w) / 2
                text.pages[0].add_overlay(fig.pages[0], pikepdf.Rectangle(x, bottom, x + w, bottom + h))
            buf = io.BytesIO()
            text.save(buf, deterministic_id=True)
        writer.append(buf)
        yield len(writer.pages) - 1, [it for it, *_ in placed]


def build_pdf(items: list[TableItem | FigureItem], path, title: str = "tropobound PSD-bounding report") -> int:
    """Write the report PDF: the items in order, with a bookmark per section and per table and figure.

    Tables are set by reportlab, consecutive figures of one section packed onto A4 pages. Returns the page count.
    """
    from pypdf import PdfReader, PdfWriter

    writer = PdfWriter()
    parents: dict[str, object] = {}

    def parent(section: str, page: int):
        if section not in parents:
            parents[section] = writer.add_outline_item(title=section, page_number=page)
        return parents[section]

    i = 0
    while i < len(items):
        it = items[i]
        if isinstance(it, TableItem):
            data, starts = _tables_pdf(it)
            first = len(writer.pages)
            writer.append(io.BytesIO(data))
            top = parent(it.section, first)
            for name, k in starts:
                writer.add_outline_item(title=name, page_number=first + k, parent=top)
            i += 1
            continue
        j = i
        while j < len(items) and isinstance(items[j], FigureItem) and items[j].section == it.section:
            j += 1
        for k, on in _figure_pages(items[i:j], writer):  # type: ignore[arg-type]
            top = parent(it.section, k)
            for f in on:
                if f.bookmark:
                    writer.add_outline_item(title=f.bookmark, page_number=k, parent=top)
        i = j
    writer.add_metadata({"/Title": title})
    writer.page_mode = "/UseOutlines"
    with open(path, "wb") as fh:
        writer.write(fh)
    return len(PdfReader(path).pages)
