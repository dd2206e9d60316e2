"""A data block in fixed columns, read column by column with pyarrow's string-to-number casts.

SINEX_TRO and NGL write every data line of a block in the same columns
(``TROPO PARAMETER WIDTH``), so a block whose lines all have one length is a
2-D array of bytes. Its fields are the runs of columns that are not blank on
every line (blank: space, tab, carriage return, and any extra separator such
as the epoch's colon). Each field is handed to :func:`pyarrow.compute.cast` as
one string array, with no Python per line: 3 to 4 times the rate of a
whitespace :func:`pandas.read_csv` of the same lines
(``benchmarks/ztd_read.py``).

The result is the one a whitespace parse gives, or ``None`` when the block is
not of that shape (lines of different lengths, a line not starting with a
space, such as a comment, a field count other
than the one asked for, a field that does not convert). The caller then reads
the block by :func:`pandas.read_csv`, which also names a malformed line.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc

__all__ = ["read_fixed_width"]

#: Bytes that are blank in every layout: space, tab, carriage return.
_BLANK = b" \t\r"


def read_fixed_width(block: bytes, dtypes: dict[str, object], separators: bytes = b"") -> pd.DataFrame | None:
    """Read a block of data lines in fixed columns, or ``None`` when it is not one.

    Parameters
    ----------
    block : bytes
        The lines, each ending in a newline.
    dtypes : dict
        Field name -> ``"category"``, :class:`numpy.int64` or
        :class:`numpy.float64`, in the fields' order on the line.
    separators : bytes, optional
        Bytes read as blanks besides space, tab and carriage return (``b":"``
        splits ``YYYY:DOY:SSSSS`` into three fields).

    Returns
    -------
    pandas.DataFrame or None
        One row per line, the ``dtypes`` columns; ``None`` when the lines differ
        in length, the fields found are not ``len(dtypes)``, or a field does not
        convert to its type.
    """
    grid = _grid(block)
    if grid is None:
        return None
    spans = _fields(grid, _BLANK + separators)
    if len(spans) != len(dtypes):
        return None
    try:
        columns = {name: _convert(grid, span, dtype) for name, span, dtype in zip(dtypes, spans, dtypes.values())}
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        return None
    return pd.DataFrame(columns)


def _grid(block: bytes) -> np.ndarray | None:
    """Return the block as (lines, line length) bytes, or ``None`` when it is not one.

    ``None`` when its lines differ in length or one does not start with a space (as every SINEX data line does; a
    comment starts with ``*``).
    """
    width = block.find(b"\n") + 1
    if width <= 1 or len(block) % width or block.count(b"\n") != len(block) // width:
        return None
    grid = np.frombuffer(block, np.uint8).reshape(-1, width)
    return grid if (grid[:, -1] == 10).all() and (grid[:, 0] == 32).all() else None


def _fields(grid: np.ndarray, blanks: bytes) -> list[tuple[int, int]]:
    """(first, end) column of each run of columns that is not blank on every line."""
    is_blank = np.zeros(256, bool)
    is_blank[list(blanks + b"\n")] = True
    low, high = grid.min(axis=0), grid.max(axis=0)
    filled = ~(is_blank[low] & is_blank[high])
    for k in np.flatnonzero(~filled & (low != high)):  # two kinds of blank in one column: look at each line
        filled[k] = not is_blank[grid[:, k]].all()
    edges = np.flatnonzero(np.diff(np.r_[False, filled, False].astype(np.int8)))
    return list(zip(edges[0::2].tolist(), edges[1::2].tolist()))


def _convert(grid: np.ndarray, span: tuple[int, int], dtype: object):
    """One field of every line, trimmed, cast to ``dtype``."""
    a, b = span
    text = np.ascontiguousarray(grid[:, a:b])
    n, w = text.shape
    offsets = pa.py_buffer(np.arange(0, (n + 1) * w, w, dtype=np.int64))
    strings = pc.utf8_trim_whitespace(pa.Array.from_buffers(pa.large_string(), n, [None, offsets, pa.py_buffer(text)]))
    if dtype == "category":
        return strings.dictionary_encode().to_pandas()
    return pc.cast(strings, pa.from_numpy_dtype(np.dtype(dtype))).to_numpy()
