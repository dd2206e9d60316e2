"""CF-1.8 conventions for every netCDF file the workflow writes (checked by compliance-checker's ``cf:1.8``).

One place decides how a dataset is encoded on disk, so that each writer
(:func:`tropobound.io.files.write_netcdf`, the PSD bundles, the validated
copy of the residuals) gives the same conventions:

- ``Conventions = "CF-1.8"`` and a ``history`` line naming the tool and the
  time of writing (CF 2.6.2);
- coordinate variables carry no ``_FillValue`` (CF 2.5.1);
- 64-bit integers, which CF 1.8 does not list among its types (CF 2.2), are
  written as 32-bit integers when their values fit, else as doubles;
  times as doubles, in their source's units or else seconds since
  1970-01-01;
- numeric variables of one dimension or more are compressed (zlib level 4
  with byte shuffle), unless their writer decides (the residuals' copy is
  not deflated: :func:`tropobound.io.residuals.residual_encoding`); text is
  not (netCDF-4 cannot compress strings).
"""

from __future__ import annotations

import datetime as _dt
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["CONVENTIONS", "COMPRESSION", "COORDINATE_ATTRS", "history_line", "cf_encoding", "conform"]

CONVENTIONS = "CF-1.8"
COMPRESSION = {"zlib": True, "complevel": 4, "shuffle": True}
_INT32 = np.iinfo(np.int32)

#: CF attributes of the coordinates the package's files share (a variable's own attributes win).
COORDINATE_ATTRS = {
    "time": {"standard_name": "time", "long_name": "time"},
    "lat": {"units": "degrees_north", "standard_name": "latitude"},
    "lon": {"units": "degrees_east", "standard_name": "longitude"},
    "height": {"units": "m", "long_name": "station height"},
}


def history_line(now: _dt.datetime | None = None, *, timed: bool = True) -> str:
    """``"<UTC ISO time> tropobound <version>"``: one line of the CF ``history`` attribute.

    ``timed=False`` leaves the time out, for a file that is a function of its arguments alone (the generated
    default fleet), so that writing it again gives the same bytes and the same SHA-256.
    """
    from tropobound import __version__

    if not timed:
        return f"tropobound {__version__}"
    now = now or _dt.datetime.now(_dt.UTC)
    return f"{now.strftime('%Y-%m-%dT%H:%M:%SZ')} tropobound {__version__}"


def _fits_int32(values: np.ndarray) -> bool:
    return values.size == 0 or (int(values.min()) >= _INT32.min and int(values.max()) <= _INT32.max)


def cf_encoding(ds: xr.Dataset, encoding: dict | None = None) -> dict:
    """Return the ``to_netcdf`` encoding of ``ds`` under this module's rules, merged under ``encoding``.

    A writer's own entries (e.g. the residuals' chunks) win.
    """
    own = encoding or {}
    out: dict[str, dict] = {}
    for name, var in ds.variables.items():
        enc: dict = {}
        kind = var.dtype.kind
        if name in ds.dims:
            enc["_FillValue"] = None
        if kind == "M":
            enc.update(units=var.encoding.get("units", "seconds since 1970-01-01T00:00:00Z"), dtype="float64")
        elif kind in "iu" and var.dtype.itemsize == 8:
            enc["dtype"] = "int32" if _fits_int32(np.asarray(var.values)) else "float64"
        if kind in "iufb" and var.ndim >= 1 and name not in ds.dims and "zlib" not in own.get(name, {}):
            enc.update(COMPRESSION)
        out[str(name)] = enc
    for name, enc in own.items():
        out.setdefault(name, {}).update(enc)
    return out


def conform(ds: xr.Dataset, encoding: dict | None = None) -> tuple[xr.Dataset, dict]:
    """Return ``ds`` with its CF attributes and its :func:`cf_encoding`.

    The CF global attributes (``Conventions``, ``history`` appended to any earlier line) and the shared coordinates'
    attributes (:data:`COORDINATE_ATTRS`) where missing.
    """
    ds = ds.copy()
    for name, attrs in COORDINATE_ATTRS.items():
        if name in ds.variables:
            keep = {k: v for k, v in attrs.items() if not (k == "units" and ds[name].dtype.kind == "M")}
            ds[name].attrs = keep | dict(ds[name].attrs)
    ds.attrs["Conventions"] = CONVENTIONS
    earlier = str(ds.attrs.get("history", "")).strip()
    ds.attrs["history"] = f"{earlier}\n{history_line()}" if earlier else history_line()
    return ds, cf_encoding(ds, encoding)
