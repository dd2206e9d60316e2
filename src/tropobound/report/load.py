"""Reading a run's outputs (and the IMU target's) for the reports."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import xarray as xr

from tropobound.io.files import read_table
from tropobound.io.products import PSDBundles, bundle_path
from tropobound.io.residuals import open_validated

__all__ = ["RunOutputs", "RunSummary", "load_run", "load_summary", "ImuOutputs", "load_imu", "INDEX", "MARGINS"]

INDEX = "index.json"  # the figure directory's list of figures, in report order


MARGINS = "margins.csv"


@dataclass
class RunOutputs:
    """Everything the figures of one run (one residual set, one bound) are drawn from.

    ``verify`` and ``verify_summary`` are only needed by the final report
    (:func:`assemble_reports`), not by :func:`draw_figures`.
    """

    name: str
    model: dict
    envelope: xr.Dataset
    frontier: pd.DataFrame
    segments: pd.DataFrame
    residuals: xr.Dataset
    psd: Mapping  # station -> xarray.Dataset of its segment PSDs (a dict, or io.products.PSDBundles read on access)
    verify: dict | None = None
    verify_summary: pd.DataFrame | None = None
    comparison: pd.DataFrame | None = None  # verify/model_comparison.csv
    margins: pd.DataFrame | None = None  # per-station margins from the batches' summaries (stages.summaries)
    curves: xr.Dataset | None = None  # Figure 4's reduced segment PSDs from the batches' summaries


@dataclass
class RunSummary:
    """The small outputs of one run that the final report reads: no PSD or residual arrays."""

    name: str
    model: dict
    envelope: xr.Dataset
    segments: pd.DataFrame
    verify: dict
    verify_summary: pd.DataFrame
    margins: pd.DataFrame
    figures: list  # dicts from the figure directory's index: name, section, caption, png, pdf
    figdir: Path
    comparison: pd.DataFrame | None = None  # verify/model_comparison.csv: the example filters under each bound
    coverage: dict | None = None  # model/coverage.json: the calibration (stages.coverage)
    coverage_margins: pd.DataFrame | None = None  # model/coverage.csv: the envelope-setting units per frequency
    bias: pd.DataFrame | None = None  # verify/bias.csv: per station, the bias bounds (noise.bias)
    frontier: pd.DataFrame | None = None  # model/frontier.csv: the tightest bound per tau
    groups: list | None = None  # model/groups.json: the bounds per group (bound.groups), the global row first
    exports: dict | None = None  # model/exports/troposphere.json: the forms a GNSS engine reads (stages.export)


def load_run(
    name: str,
    prefix: str | Path,
    verify: bool = True,
    psd_files: list | None = None,
    summary_files: list | None = None,
    residuals: tuple | None = None,
) -> RunOutputs:
    """Read a run's outputs from ``prefix`` (e.g. ``results/`` or ``results/gpt2w/``).

    With ``verify`` False the model is the fit before the Kalman check
    (``model/fit.json``); otherwise the checked ``model/fleet_model.json``
    and the check itself. ``psd_files`` are the PSD bundles to read (the
    workflow passes its own outputs); by default every
    ``psd/batches/{batch}.nc`` of the run's batches (named by the segment
    tables beside them, so no path comes from the data). ``residuals`` is the
    ``(store, variable)`` the stages read (:func:`~tropobound.io.residuals.open_validated`);
    by default the one ``data/validation.json`` names: the validated copy, or the source.
    """
    p = Path(prefix)
    segs = read_table(p / "segments.csv")
    if psd_files is None:
        psd_files = [bundle_path(t) for t in sorted((p / "psd" / "batches").glob("*.segments.csv"))]
    psd = PSDBundles(psd_files)
    return RunOutputs(
        name=name,
        model=json.loads((p / "model" / ("fleet_model.json" if verify else "fit.json")).read_text()),
        envelope=xr.load_dataset(p / "envelope.nc", engine="netcdf4"),
        frontier=pd.read_csv(p / "model" / "frontier.csv"),
        segments=segs,
        # opened, not loaded: a page reads its own stations only
        residuals=open_validated(*(residuals or _store(p))),
        psd=psd,
        verify=json.loads((p / "verify" / "verify.json").read_text()) if verify else None,
        verify_summary=read_table(p / "verify" / "summary.csv") if verify else None,
        comparison=read_table(p / "verify" / "model_comparison.csv") if verify else None,
        **_summaries(summary_files, p / "envelope.nc"),
    )


def _store(prefix: Path) -> tuple:
    """Return the residual store and variable a run's stages read, from its record of validation."""
    record = json.loads((prefix / "data" / "validation.json").read_text())
    if record["copy"]:
        return prefix / "data" / "residuals.nc", "residual"
    return record["store"], record["variable"]


def _summaries(files: list | None, envelope: Path) -> dict:
    if not files:
        return {}
    from tropobound.stages.summaries import read_summaries

    bound = xr.load_dataset(envelope, engine="netcdf4")["bound"].values
    margins, curves = read_summaries(files, bound)
    return {"margins": margins, "curves": curves}


def load_summary(name: str, prefix: str | Path, figdir: str | Path, groups: bool = False) -> RunSummary:
    """Read what the final report needs of a run: model, segments, Kalman check, and its figure directory; ``groups``.

    The bounds per group too (``bound.groups`` set; a groups.json of an earlier run is not read).
    """
    p, d = Path(prefix), Path(figdir)
    return RunSummary(
        name=name,
        model=json.loads((p / "model" / "fleet_model.json").read_text()),
        envelope=xr.load_dataset(p / "envelope.nc", engine="netcdf4"),
        segments=read_table(p / "segments.csv"),
        verify=json.loads((p / "verify" / "verify.json").read_text()),
        verify_summary=read_table(p / "verify" / "summary.csv"),
        margins=read_table(d / MARGINS),
        figures=json.loads((d / INDEX).read_text()),
        figdir=d,
        comparison=read_table(p / "verify" / "model_comparison.csv"),
        coverage=json.loads((p / "model" / "coverage.json").read_text()),
        coverage_margins=pd.read_csv(p / "model" / "coverage.csv"),
        bias=read_table(p / "verify" / "bias.csv"),
        frontier=pd.read_csv(p / "model" / "frontier.csv"),
        groups=json.loads((p / "model" / "groups.json").read_text()) if groups else None,
        exports=_json_if(p / "model" / "exports" / "troposphere.json"),
    )


def _json_if(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.exists() else None


@dataclass
class ImuOutputs:
    """What the IMU section shows: the model, the envelope, every recording's spectra, the datasheet."""

    model: dict
    envelope: xr.Dataset
    spectra: list  # xarray.Dataset per recording (tropobound.imu.spectra)
    feasible: pd.DataFrame


def load_imu(prefix: str | Path, spectra_files: list) -> ImuOutputs:
    """Load the IMU model, envelope and feasible set under ``prefix``, and the recordings' spectra."""
    p = Path(prefix)
    return ImuOutputs(
        model=json.loads((p / "model.json").read_text()),
        envelope=xr.load_dataset(p / "envelope.nc", engine="netcdf4"),
        spectra=[xr.load_dataset(s, engine="netcdf4") for s in spectra_files],
        feasible=pd.read_csv(p / "feasible.csv"),
    )
