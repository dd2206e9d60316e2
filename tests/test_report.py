"""The report module on its own: no backend switch at import, figures from plain data."""

from __future__ import annotations

import subprocess
import sys


def test_import_leaves_the_users_matplotlib_backend_alone():
    code = "import matplotlib; matplotlib.use('svg'); import tropobound.report; print(matplotlib.get_backend())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "svg"


def test_window_figure_renders_png_and_a_pdf_page():
    from tropobound.report.figures import fig_window
    from tropobound.report.render import render

    png, pdf = render(fig_window(64800.0, 129600.0), "Window", "the Langel window")
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and pdf[:5] == b"%PDF-"
