"""The manual (docs/): it builds with warnings as errors, its code runs, and it holds no history but the benchmarks'."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from conftest import ROOT

DOCS = ROOT / "docs"

#: A commit hash or an issue number: history, which belongs to CHANGELOG.md and the benchmark stamps only.
HISTORY = re.compile(r"\bcommit [0-9a-f]{7,40}\b|\b[Ii]ssues? #?\d+\b|\bat [0-9a-f]{7}\b")


def _pages() -> list:
    return sorted(p for p in DOCS.rglob("*.md") if "_build" not in p.parts)


def test_the_manual_builds_with_warnings_as_errors(tmp_path):
    """Sphinx (myst-parser, autodoc, numpydoc) over every page: a broken reference, a bad docstring, a page
    left out of the table of contents or a missing include fails the build."""
    res = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", str(DOCS), str(tmp_path / "html")],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr[-4000:]
    index = (tmp_path / "html" / "index.html").read_text()
    for page in ("getting-started", "configuration", "reference/records", "api", "benchmarks", "changelog"):
        assert f'href="{page}.html"' in index, page
    api = (tmp_path / "html" / "api.html").read_text()
    assert "tropobound.api.fit_bound" in api and "Eq. 19" in api  # generated from the docstrings


@pytest.mark.slow
@pytest.mark.parametrize("page", ["method.md"])
def test_a_pages_python_blocks_run_as_written(page):
    """Every ``python`` block of the page, in order, in one namespace (``code-block`` ones are illustrations:
    a cluster, your own file). docs/library.md is run by tests/unit/test_api.py."""
    blocks = re.findall(r"^```python\n(.*?)^```", (DOCS / page).read_text(), flags=re.S | re.M)
    assert blocks, page
    namespace: dict = {}
    for code in blocks:
        exec(compile(code, str(DOCS / page), "exec"), namespace)


def test_every_python_block_is_run_by_a_test():
    """A runnable block (```python) is on a page that a test runs; anything else is a ``code-block``."""
    run = {"library.md", "method.md"}
    pages = {p.name for p in _pages() if re.search(r"^```python$", p.read_text(), flags=re.M)}
    assert pages <= run, pages - run


def test_readme_is_short_and_the_docs_hold_no_history():
    """README.md <= 250 lines; no commit hash or issue number in the README or the manual's pages (the benchmark
    tables under docs/benchmarks/ carry their date and commit, CHANGELOG.md the history)."""
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 250
    texts = {"README.md": readme, "CHANGELOG.md": (ROOT / "CHANGELOG.md").read_text()}
    texts |= {str(p.relative_to(ROOT)): p.read_text() for p in _pages() if p.parent.name != "benchmarks"}
    found = {name: HISTORY.findall(t) for name, t in texts.items() if HISTORY.search(t)}
    assert not found, found


def test_every_benchmark_table_is_stamped_and_included():
    """Each file under docs/benchmarks/ was written by a script (its first line: script, date, commit) and is
    included by a page."""
    pages = "\n".join(p.read_text() for p in _pages() if p.parent.name != "benchmarks")
    tables = sorted((DOCS / "benchmarks").glob("*.md"))
    assert tables
    for t in tables:
        first = t.read_text().splitlines()[0]
        assert re.fullmatch(r"\*benchmarks/\w+\.py, \d{4}-\d\d-\d\d, commit [0-9a-f]{7,}.*\*", first), (t.name, first)
        assert f"{{include}} benchmarks/{t.name}" in pages, t.name
