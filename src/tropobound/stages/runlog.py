"""Logging for workflow scripts: everything, including a failure's message, goes to the rule's log.

Each job's log also says how long its process ran before the job's work began (the interpreter, Snakemake's
script preamble and the imports) and how long the work took, in the lines :data:`STARTUP_LINE` and
:data:`WORK_LINE` (``benchmarks/workflow_run.py`` reads them back per job).
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time
import traceback
from collections.abc import Iterator

from tropobound.errors import ConfigError, GuaranteeBroken, InputError

__all__ = ["logged", "STARTUP_LINE", "WORK_LINE", "process_age_s"]

#: The log lines with a job's start-up (process start to work) and work, s.
STARTUP_LINE, WORK_LINE = "job start-up (interpreter, preamble, imports): %.3f s", "job work: %.3f s"


def process_age_s() -> float | None:
    """Return the seconds since this process started (``psutil``, which Snakemake brings), or None without it."""
    try:
        import psutil
    except ImportError:
        return None
    return time.time() - psutil.Process().create_time()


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
    age, t0 = process_age_s(), time.perf_counter()
    if age is not None:
        logger.info(STARTUP_LINE, age)
    try:
        yield logger
        logger.info(WORK_LINE, time.perf_counter() - t0)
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
