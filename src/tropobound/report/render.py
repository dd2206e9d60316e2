"""Figures to PNG bytes and placed A4 PDF pages."""

from __future__ import annotations

import io

import matplotlib.image
import pandas as pd
from matplotlib.figure import Figure

from tropobound.report.figures import PAGE, PAGE_FIGURES

__all__ = ["table_page", "png_bytes", "pdf_bytes", "placed_page", "render", "render_page"]


def table_page(title: str, tables: list[tuple[str, pd.DataFrame]]) -> Figure:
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


def png_bytes(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return buf.getvalue()


def pdf_bytes(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="pdf", metadata={"CreationDate": None})
    return buf.getvalue()


def placed_page(png: bytes, size: tuple[float, float], section: str, caption: str) -> bytes:
    """One A4 PDF page: a heading, the figure's image as drawn once for the PNG, and its caption."""
    w, h = size
    page = Figure(figsize=PAGE)
    page.text(0.06, 0.97, section, fontsize=11, weight="bold", va="top")
    frac = min(0.86, 0.88 * h / w * PAGE[0] / PAGE[1])
    ax = page.add_axes([0.04, 0.93 - frac, 0.92, frac])
    ax.imshow(matplotlib.image.imread(io.BytesIO(png), format="png"), interpolation="none")
    ax.axis("off")
    page.text(0.06, 0.91 - frac, caption, fontsize=8, va="top", wrap=True)
    out = pdf_bytes(page)
    return out


def render(fig: Figure, section: str, caption: str) -> tuple[bytes, bytes]:
    """A figure as PNG bytes and as a placed A4 PDF page."""
    png = png_bytes(fig)
    size = tuple(fig.get_size_inches())
    return png, placed_page(png, size, section, caption)


def render_page(kind: str, data: dict, section: str, caption: str) -> tuple[bytes, bytes]:
    """A page of :data:`~tropobound.report.figures.PAGE_FIGURES` drawn from its data (PNG, PDF page)."""
    return render(PAGE_FIGURES[kind](data), section, caption)
