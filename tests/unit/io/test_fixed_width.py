"""Fixed-column blocks (io.fixed_width): the same table as a whitespace read_csv, or None and the caller falls back."""

import io

import numpy as np
import pandas as pd
import pytest

from tropobound.io.fixed_width import read_fixed_width
from tropobound.io.sinex import read_sinex_tro
from tropobound.synthetic.products import network, write_sinex_tro

DTYPES = {"site": "category", "year": np.int64, "doy": np.int64, "sec": np.int64, "a": np.float64, "b": np.float64}


def _block(rng, n=500) -> bytes:
    """SINEX-like lines in fixed columns: right-aligned values of mixed sign, widths and an exponent form."""
    sites = rng.choice(["ZIMM00CHE", "WTZR", "ABMF00GLP"], n)
    a = rng.normal(0, 100, n) * 10.0 ** rng.integers(-4, 2, n)  # |a| < 1e5: every line one width
    b = rng.normal(0, 1, n)
    lines = [
        f" {s:<9} 2021:{d:03d}:{t:05d} {x:12.5f} {y:10.3e}\n"
        for s, d, t, x, y in zip(sites, rng.integers(1, 366, n), rng.integers(0, 86400, n), a, b)
    ]
    return "".join(lines).encode()


def _whitespace(block: bytes) -> pd.DataFrame:
    return pd.read_csv(io.BytesIO(block.replace(b":", b" ")), sep=r"\s+", header=None, names=list(DTYPES), dtype=DTYPES)


def test_a_fixed_column_block_gives_exactly_the_whitespace_parse():
    block = _block(np.random.default_rng(3))
    got = read_fixed_width(block, DTYPES, separators=b":")
    assert got is not None
    want = _whitespace(block)
    pd.testing.assert_frame_equal(got, want, check_exact=True, check_categorical=False)
    assert list(got["site"].astype(str)) == list(want["site"].astype(str))
    assert got["a"].to_numpy().tobytes() == want["a"].to_numpy().tobytes()  # bit for bit


@pytest.mark.parametrize(
    "change",
    [
        "a line longer than the others",
        "a comment line",
        "a field that is not a number",
        "a field fewer than described",
        "two short lines in one line's width",
        "a signed integer",
    ],
)
def test_a_block_not_in_fixed_columns_is_left_to_the_whitespace_reader(change):
    lines = _block(np.random.default_rng(4), 20).decode().splitlines(keepends=True)
    width = len(lines[0])
    if change == "a line longer than the others":
        lines[5] = lines[5][:-1] + "  \n"
    elif change == "a comment line":
        lines[5] = "*" + lines[5][1:]
    elif change == "a field that is not a number":
        lines[5] = lines[5][: width - 6] + "x.xxx\n"
    elif change == "a field fewer than described":
        lines = [line[: width - 12] + "\n" for line in lines]
    elif change == "two short lines in one line's width":
        half = width // 2
        lines[5] = lines[5][: half - 1] + "\n" + " " * (width - half - 1) + "\n"
    elif change == "a signed integer":
        lines[5] = lines[5][:16] + "+" + lines[5][17:]  # the day of year as +DD
    block = "".join(lines).encode()
    assert read_fixed_width(block, DTYPES, separators=b":") is None


def test_a_sinex_file_out_of_its_columns_is_read_to_the_same_solution(tmp_path):
    net = network(3, 4, 300.0, seed=2)
    path = write_sinex_tro(tmp_path / "W.TRO", net, version="2.00", sample_interval_s=300.0)
    text = path.read_text().splitlines(keepends=True)
    k = text.index("+TROP/SOLUTION\n") + 7
    shifted = tmp_path / "S.TRO"
    shifted.write_text("".join(text[:k] + [text[k].replace(" ", "   ", 1)] + text[k + 1 :]))  # one line wider
    fixed, fallback = read_sinex_tro(path).solution, read_sinex_tro(shifted).solution
    pd.testing.assert_frame_equal(fixed, fallback, check_exact=True, check_categorical=False)
    assert len(fixed) == 3 * 4 * 288
