"""Logging for workflow scripts: everything, including a failure's message, goes to the rule's log."""

from __future__ import annotations

import contextlib
import logging
import sys
from collections.abc import Iterator

__all__ = ["logged"]


@contextlib.contextmanager
def logged(path: str, name: str = "tropobound") -> Iterator[logging.Logger]:
    """Log to ``path`` (and stderr); an exception is logged with its message, then re-raised."""
    logger = logging.getLogger(name)
    logger.setLevel(logging.INFO)
    fmt = logging.Formatter("%(asctime)s %(levelname)s %(message)s")
    handlers = [logging.FileHandler(path, mode="w"), logging.StreamHandler(sys.stderr)]
    for h in handlers:
        h.setFormatter(fmt)
        logger.addHandler(h)
    try:
        yield logger
    except Exception as exc:
        logger.error("%s: %s", type(exc).__name__, exc)
        raise
    finally:
        for h in handlers:
            logger.removeHandler(h)
            h.close()
