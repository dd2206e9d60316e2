"""The penalised change-point search of the segmentation and of the fault detector, by windows.

Both searches are PELT with the least-squares cost (``ruptures.KernelCPD``
with a linear kernel) on a series of block statistics. PELT prunes well only
when change points are frequent; on a quiet record its cost grows with the
square of the record's length (measured on 6 h blocks: 17 ms for one year,
72 ms for two, 334 ms for four, 1.3 s for eight). A record longer than one
window is therefore searched window by window, the windows overlapping, and
each window keeps the change points of its own central part: the cost is
linear in the record's length, and a change near a window's edge is found by
the window that holds it in its centre. A record of one window (a year of
6 h blocks) is searched in one call, exactly as before.
"""

from __future__ import annotations

import numpy as np

__all__ = ["changepoints", "window_samples", "WINDOW_S"]

#: Length of one search window, s: a year and a day, so that a one-year record is one window.
WINDOW_S = 366 * 86400.0


def window_samples(block_s: float) -> int:
    """Blocks of ``block_s`` seconds in one search window (:data:`WINDOW_S`)."""
    return int(np.ceil(WINDOW_S / block_s))


def changepoints(z: np.ndarray, min_size: int, pen: float, window: int) -> list[int]:
    """Change points of ``z`` (mean changes, least squares, penalty ``pen`` per change).

    Parameters
    ----------
    z : numpy.ndarray
        The block statistics, 1-D, no NaN.
    min_size : int
        Fewest samples between change points within a window.
    pen : float
        Penalty per change point (in the units of ``z`` squared), computed by
        the caller for the whole record.
    window : int
        Samples per search window; ``z`` no longer than this is searched at
        once. Windows overlap by ``max(window // 4, 2 min_size)`` (and are at
        least four overlaps long).

    Returns
    -------
    list of int
        Interior change points in increasing order, then ``len(z)`` (the
        convention of ``ruptures``' ``predict``). Two change points found by
        neighbouring windows may be closer than ``min_size``: the callers
        merge short pieces.
    """
    import ruptures as rpt  # here, not at the top: it costs 0.9 s (scipy.signal) that readers of params skip

    n = int(z.size)

    def search(a: int, b: int) -> list[int]:
        return [a + int(k) for k in rpt.KernelCPD(kernel="linear", min_size=min_size).fit(z[a:b]).predict(pen=pen)]

    if n <= window:
        return search(0, n)
    overlap = max(window // 4, 2 * int(min_size))
    window = max(int(window), 4 * overlap)
    out: list[int] = []
    a = 0
    while True:
        b = min(a + window, n)
        lo = a + overlap // 2 if a > 0 else 0
        hi = b - overlap // 2 if b < n else n
        out += [k for k in search(a, b)[:-1] if lo <= k < hi]
        if b == n:
            return out + [n]
        a += window - overlap
