"""What planning knows of each measured-delay file before any job runs: its kind, stations, years and size.

Measured delays are read scattered: the files are cut into groups, one ``ztd_parse`` job each
(:func:`ztd_file_groups`), and the station batches are gridded from every group that holds one of
their stations (:func:`groups_of_stations`). Both need only each file's *inventory*
(:func:`ztd_inventory`): its kind, its stations and its span, read from its name or its header, never
from its data block, so that building the DAG of a network of thousands of station-years costs
seconds, not the read.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tropobound.config import check_path
from tropobound.errors import ConfigError, InputError
from tropobound.ids import check_id, check_ids

__all__ = [
    "FileInventory",
    "ztd_inventory",
    "ztd_file_groups",
    "groups_of_stations",
    "inventory_years",
    "deployed_model_path",
]

_NGL_YEAR = re.compile(r"^[A-Za-z0-9]{4}\.(?P<year>\d{4})\.")
#: Text per byte of a compressed file (gzip of SINEX text is about 1:6 to 1:10): for sizing groups only.
COMPRESSION = 8.0


@dataclass(frozen=True)
class FileInventory:
    """What planning knows of one measured-delay file.

    Attributes
    ----------
    path : str
    kind : {"suominet", "ngl", "sinex", "bernese", "rtklib"}
    stations : tuple of str
        4-character station ids (checked by :mod:`tropobound.ids`).
    years : tuple of int
        First and last calendar year of the file's epochs (as far as its name or header tells).
    text_bytes : float
        Its size as text (compressed files scaled by :data:`COMPRESSION`), for sizing jobs.
    """

    path: str
    kind: str
    stations: tuple[str, ...]
    years: tuple[int, int]
    text_bytes: float

    @property
    def per_station(self) -> bool:
        """Whether the file holds one station (SuomiNet, NGL): such files are grouped by station."""
        return self.kind in ("suominet", "ngl")


def _text_bytes(path: Path) -> float:
    size = float(path.stat().st_size)
    return size * COMPRESSION if path.suffix.lower() in (".gz", ".zip") else size


def _sinex_entry(path: Path) -> tuple[str, tuple[str, ...], tuple[int, int]]:
    from tropobound.io.sinex import read_sinex_tro, sinex_site_codes

    codes, (start, end) = sinex_site_codes(path)
    if not codes:  # no site list before the solution: read it whole (its reader names what is wrong)
        f = read_sinex_tro(path)
        ids = tuple(sorted(set(f.solution["station"])))
        t = f.solution["time"].to_numpy()
        start, end = (t.min(), t.max()) if t.size else (start, end)
    else:
        ids = tuple(sorted({check_id(c[:4].upper(), f"{path}: line {no}") for c, no in codes.items()}))
    if start is None:
        raise InputError(path, "line 1: the header's solution start and end are not epochs")
    years = (int(str(start)[:4]), int(str(end - np.timedelta64(1, "s"))[:4]))
    return "sinex", ids, years


def _entry(path: Path) -> tuple[str, tuple[str, ...], tuple[int, int]]:
    """Kind, stations and years of one file, from its name or header."""
    from tropobound.io.networks import is_bernese, is_ngl, ngl_station, read_bernese_trp  # the readers' stack
    from tropobound.io.rtklib import is_rtklib_stat, read_rtklib_stat
    from tropobound.io.sinex import is_sinex
    from tropobound.io.ztd import PLT_NAME, UNKNOWN_FILE

    name = path.name
    if is_ngl(path):
        year = int(_NGL_YEAR.match(name)["year"])
        return "ngl", (ngl_station(path),), (year, year)
    if is_sinex(path):
        return _sinex_entry(path)
    if is_bernese(path) or is_rtklib_stat(path):  # read whole: the files are small, their stations in the rows
        kind, sol = ("bernese", read_bernese_trp(path)) if is_bernese(path) else ("rtklib", read_rtklib_stat(path)[0])
        t = sol["time"].to_numpy()
        years = (int(str(t.min())[:4]), int(str(t.max())[:4])) if t.size else (1980, 1980)
        return kind, tuple(sorted(set(sol["station"]))), years
    m = PLT_NAME.match(name)
    if not m:
        raise InputError(path, UNKNOWN_FILE)
    return "suominet", (check_id(m["site"].upper(), path),), (int(m["year"]), int(m["year"]))


def ztd_inventory(paths: Iterable[str | os.PathLike]) -> list[FileInventory]:
    """Return the inventory of every file, in the sorted order of ``paths``.

    SuomiNet files and network products in one run are an error (one run takes one kind of input).
    """
    out = []
    for p in sorted(map(str, paths)):
        kind, ids, years = _entry(Path(p))
        out.append(FileInventory(p, kind, ids, years, _text_bytes(Path(p))))
    kinds = {f.kind == "suominet" for f in out}
    if len(kinds) > 1:
        raise InputError(out[0].path, "SuomiNet files and network products in one run: give one kind")
    check_ids(sorted({s for f in out for s in f.stations}), "ztd.files")
    return out


def inventory_years(inventory: Sequence[FileInventory]) -> float:
    """Calendar years the files span (at least 1): the record length the jobs' resources follow."""
    if not inventory:
        return 1.0
    return float(max(f.years[1] for f in inventory) - min(f.years[0] for f in inventory) + 1)


def ztd_file_groups(inventory: Sequence[FileInventory], max_text_mb: float) -> list[list[int]]:
    """Cut the files into ``ztd_parse`` jobs of at most ``max_text_mb`` of text each.

    The files by their place in ``inventory``; a single larger file is a job of its own.

    One-station files (SuomiNet, NGL) go by station, a station's files always in one job, stations in
    their sorted order; network files (SINEX, Bernese) in their sorted order (days, weeks).
    """
    limit = max_text_mb * 1e6
    if any(f.per_station for f in inventory):
        by_station: dict[str, list[int]] = {}
        for k, f in enumerate(inventory):
            by_station.setdefault(f.stations[0], []).append(k)
        units = [by_station[s] for s in sorted(by_station)]
    else:
        units = [[k] for k in range(len(inventory))]
    groups: list[list[int]] = []
    size = 0.0
    for unit in units:
        unit_size = sum(inventory[k].text_bytes for k in unit)
        if groups and size + unit_size <= limit:
            groups[-1] += unit
            size += unit_size
        else:
            groups.append(list(unit))
            size = unit_size
    return groups


def groups_of_stations(
    inventory: Sequence[FileInventory], groups: Sequence[Sequence[int]], stations: Iterable[str]
) -> list[int]:
    """Return the groups (by place) holding a file of any of ``stations``: what a batch's gridding reads."""
    want = set(stations)
    return [g for g, files in enumerate(groups) if any(want.intersection(inventory[k].stations) for k in files)]


def deployed_model_path(value: str | None, run_dir: str | os.PathLike = ".") -> str:
    """Return the ``monitor.model`` file, refused when unset, absent, or among the run's own results.

    A model under the run's ``results/`` is an output of the run's rules: a
    run could rewrite the very model it is monitoring against. Copy a
    deployed model out first (the README's monitor section does).
    """
    if not value:
        raise ConfigError("monitor.model", "no deployed model: set monitor.model to a fleet_model.json")
    path = check_path(str(value), "monitor.model")
    if not os.path.isfile(os.path.join(run_dir, path)):
        raise ConfigError("monitor.model", f"{path!r} is not a file")
    results = os.path.realpath(os.path.join(run_dir, "results"))
    if os.path.commonpath([results, os.path.realpath(os.path.join(run_dir, path))]) == results:
        raise ConfigError(
            "monitor.model",
            f"{path!r} is one of this run's results, which a run may rewrite: copy the deployed model out of "
            "results/ and name the copy",
        )
    return path
