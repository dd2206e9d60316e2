"""Writing the workflow's own files atomically (no partial output) and reading its tables back."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported where used: the light jobs (guarantee) need neither
    import pandas as pd
    import xarray as xr

__all__ = ["atomic_output", "write_netcdf", "write_text", "read_table"]


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path``, else it is removed.

    The file gets the permissions a plain ``open()`` would give it (0666 less
    the umask), not the 0600 of :func:`tempfile.mkstemp`; the rename replaces
    a symbolic link at ``path`` rather than writing through it.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=suffix, prefix=f".{path.name}.", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_netcdf(ds: xr.Dataset, path: str | os.PathLike, encoding: dict | None = None) -> None:
    """Write a CF-1.8 netCDF atomically (temporary file, then rename): no partial output.

    The dataset is conformed by :func:`tropobound.io.cf.conform`, with the writer's own ``encoding`` of some variables.
    """
    from tropobound.io.cf import conform

    ds, encoding = conform(ds, encoding)
    with atomic_output(path, ".nc.tmp") as tmp:
        ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding)


def write_text(text: str, path: str | os.PathLike) -> None:
    """Write a text file (JSON, CSV) atomically, like :func:`write_netcdf`."""
    with atomic_output(path) as tmp:
        tmp.write_text(text)


def read_table(path: str | os.PathLike) -> pd.DataFrame:
    """Read one of the workflow's CSV tables; a ``station`` column stays text (an id ``NA`` is not missing).

    So does a ``batch`` column (labels such as ``00001``).
    """
    import pandas as pd

    df = pd.read_csv(path, dtype={"station": str, "batch": str})
    if "station" in df.columns and df["station"].isna().any():  # read again only where pandas saw "missing"
        df["station"] = pd.read_csv(path, usecols=["station"], dtype=str, keep_default_na=False)["station"]
    return df
