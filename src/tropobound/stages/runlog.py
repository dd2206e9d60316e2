"""Logging for workflow scripts: everything, including a failure's message, goes to the rule's log."""

from __future__ import annotations

import contextlib
import logging
import sys
import traceback
from collections.abc import Iterator

from tropobound.errors import ConfigError, GuaranteeBroken, InputError

__all__ = ["logged"]


@contextlib.contextmanager
def logged(path: str, name: str = "tropobound") -> Iterator[logging.Logger]:
    """Log to ``path`` (and stderr); an exception is logged with its message.

    A refusal of the input or configuration, or a broken guarantee, is said in its message alone on
    stderr (the traceback goes to the log file) and ends the job with status 1; any other exception is
    re-raised, traceback and all, as the bug it is.
    """
    logger = logging.getLogger(name)
    logger.setLevel(logging.INFO)
    fmt = logging.Formatter("%(asctime)s %(levelname)s %(message)s")
    handlers = [logging.FileHandler(path, mode="w"), logging.StreamHandler(sys.stderr)]
    for h in handlers:
        h.setFormatter(fmt)
        logger.addHandler(h)
    try:
        yield logger
    except (InputError, ConfigError, GuaranteeBroken) as exc:  # told in words: the traceback goes to the log only
        logger.error("%s: %s", type(exc).__name__, exc)
        handlers[0].stream.write(traceback.format_exc())
        handlers[0].flush()
        raise SystemExit(1) from None
    except Exception as exc:
        logger.error("%s: %s", type(exc).__name__, exc)
        raise
    finally:
        for h in handlers:
            logger.removeHandler(h)
            h.close()
