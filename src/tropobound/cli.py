"""The ``tropobound`` command: a thin entry point over Snakemake, run in the workflow's directory.

::

    tropobound run [SNAKEMAKE ARGS]             snakemake (all targets; --cores 2 unless cores/jobs/profile given)
    tropobound rerun STATION [--model M] [ARGS]  recompute one station's PSD job and everything downstream
    tropobound report [PATH] [ARGS]             snakemake --report PATH (default results/report/report.html)
    tropobound monitor MODEL [ARGS]             snakemake monitor with monitor.model MODEL (non-zero if exceeded)
    tropobound data list|fetch NAME [--from DIR] the example data sets (tropobound.datasets)
    tropobound export [--format F] [--dt S] [RUN_DIR]  the bound as kalibr/VINS-Fusion/RTKLIB/JSON (Kalman-checked)

``run`` ends with one line per fitted model: its sigma and tau, and the
coverage requested and reached (the model file's claim). ``rerun`` finds the batch holding the station in the last run's
``results/[{model}/]psd/stations.csv`` and runs ``snakemake --forcerun`` on
that batch's PSD file (a PSD job computes a batch of stations; see
``psd.batch_size``).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from tropobound.errors import InputError
from tropobound.ids import check_id

__all__ = ["main", "data", "export", "monitor", "rerun_target", "model_summaries", "USAGE"]

#: The command's help, as plain text (the module docstring is the developers' reStructuredText).
USAGE = """usage: tropobound COMMAND [ARGS]

commands:
  run [SNAKEMAKE ARGS]              run the workflow (all targets; --cores 2 unless cores, jobs or a
                                    profile is given), then print each model's sigma, tau and coverage
  rerun STATION [--model M] [ARGS]  recompute the PSD job holding STATION and everything downstream
  report [PATH] [ARGS]              Snakemake's offline report (default results/report/report.html)
  monitor MODEL [ARGS]              judge the configured data against the deployed model MODEL (a copy of a
                                    fleet_model.json); exits non-zero when a station exceeds it
  data list                         the example data sets, and whether the data cache holds them
  data fetch NAME [--from DIR]      fetch data set NAME into the data cache ($TROPOBOUND_DATA), each file
                                    checked against its SHA-256; --from DIR takes a local copy instead
  export [--format F] [--dt S] [RUN_DIR]
                                    a finished run's bound in the form your filter reads, each form still a
                                    bound and Kalman-checked: F is kalibr (kalibr/OpenVINS imu.yaml), vins
                                    (VINS-Fusion), rtklib (stats-prntrop) or json (all, the default); the
                                    files go to results/[{model}/]model/exports/ and results/imu/exports/;
                                    --dt S adds the FOGM's discrete (phi, q) at S seconds

options:
  -h, --help                        this help
  --version                         the installed tropobound version

Run it in the workflow's directory; further arguments go to Snakemake, whose exit status is returned."""

#: The commands.
COMMANDS = ("run", "rerun", "report", "monitor", "data", "export")

_HAS_CORES = ("--cores", "-c", "--jobs", "-j", "--profile", "--workflow-profile", "--executor", "-e")


def _snakemake(args: list[str], rerun: bool = False) -> int:
    """Run Snakemake in the current directory.

    A directory holding a run's record reruns that run (:func:`tropobound.runs.recorded_arguments`: ``rerun`` always,
    the other commands inside a ``--directory`` run, which has no Snakefile of its own).
    """
    from tropobound.runs import recorded_arguments

    record = recorded_arguments(args, always=rerun)
    if record:
        print(f"tropobound: rerunning this directory's recorded run ({' '.join(record)})", file=sys.stderr)
    if not any(a.split("=", 1)[0] in _HAS_CORES or a.startswith(("-c", "-j")) for a in args):
        args = ["--cores", "2", *args]
    return subprocess.call([sys.executable, "-m", "snakemake", *args, *record])


def model_summaries(results: str | Path = "results") -> list[str]:
    """One line per model a run wrote (``results/[{model}/]model/fleet_model.json``, ``results/imu/model.json``).

    The bound and the coverage it claims, then its warnings.
    """
    import json

    from tropobound.tolerance import percent

    lines = []
    root = Path(results)
    for path in sorted([*root.glob("model/fleet_model.json"), *root.glob("*/model/fleet_model.json")]):
        m = json.loads(path.read_text())
        req = m.get("coverage_requested")
        asked = f"requested {percent(req)}" if req else "uncalibrated (bound.coverage null)"
        lines.append(
            f"{path}: {m['model']} sigma {100 * m['sigma_m']:.2f} cm, tau {m['tau_s'] / 3600:.2f} h; coverage "
            f"{asked}, reached {percent(m.get('coverage_reached', 0.0))} of new stations' true PSDs with "
            f"{percent(m.get('confidence', 0.95))} confidence ({m.get('coverage_method', 'rank')}; "
            f"{m.get('n_units', 0)} {m.get('held_out', 'station')} units held out)"
        )
        lines += [f"  {line}" for line in price_lines((m.get("coverage") or {}).get("price_curve") or [])]
        lines += [f"  warning: {w}" for w in m.get("warnings", [])]
    imu = root / "imu" / "model.json"
    if imu.exists():
        m = json.loads(imu.read_text())
        lines.append(
            f"{imu}: coverage requested {percent(m.get('coverage_requested') or 0)}, reached "
            f"{percent(m.get('coverage_reached', 0.0))} on every channel with {percent(m.get('confidence', 0.95))} "
            f"confidence ({m.get('n_units', 0)} recordings)"
        )
        lines += [f"  warning: {w}" for w in m.get("warnings", [])]
    return lines


def price_lines(curve: list[dict]) -> list[str]:
    """Return the price curve (``coverage.json``'s ``price_curve``) as lines: sigma at each level, and how."""
    from tropobound.tolerance import percent

    if not curve:
        return []
    out = ["price by level (the same units; bound.coverage chooses):"]
    for p in curve:
        mark = " (requested)" if p["requested"] else ""
        if p["method"] == "refused":
            out.append(f"  {percent(p['level'])}{mark}: refused: {p['why']}")
        else:
            out.append(
                f"  {percent(p['level'])}{mark}: sigma {100 * p['sigma_m']:.2f} cm, lift {p['lift_db']:.2f} dB "
                f"({p['method']}; reached {percent(p['reached'])})"
            )
    return out


def rerun_target(station: str, model: str = "", results: str | Path = "results") -> str:
    """Return the PSD bundle (``results/[{model}/]psd/batches/{batch}.nc``) whose job computes ``station``.

    Raises
    ------
    tropobound.errors.InputError
        If the station id breaks the id rule, the run has no station index
        yet, or the station is not in it.
    """
    import csv  # not pandas: the command's own start is part of every rerun's wait

    station = check_id(station, "the command line")
    prefix = Path(results) / check_id(model, "--model", "model") if model else Path(results)
    index = prefix / "psd" / "stations.csv"
    if not index.exists():
        raise InputError(index, "no station index: run the workflow once (tropobound run) before a rerun")
    with open(index, newline="") as fh:
        batches = {row["station"]: row["batch"] for row in csv.DictReader(fh)}
    if station not in batches:
        raise InputError(index, f"station {station!r} is not in this run ({len(batches)} stations)")
    return str(prefix / "psd" / "batches" / f"{check_id(batches[station], index, 'batch')}.nc")


def monitor(args: list[str]) -> int:
    """``tropobound monitor MODEL [ARGS]``: ``snakemake monitor`` with ``monitor.model`` set; Snakemake's status."""
    import json

    if not args or args[0].startswith("-"):
        print(
            "tropobound monitor: give the deployed model, e.g. tropobound monitor deployed/fleet_model.json",
            file=sys.stderr,
        )
        return 2
    setting = "monitor=" + json.dumps({"model": args[0]})
    rest = list(args[1:])
    if "--config" in rest:  # one --config: Snakemake keeps the last
        rest.insert(rest.index("--config") + 1, setting)
    else:
        rest += ["--config", setting]
    return _snakemake(["monitor", *rest])  # the rule monitor logs the verdict, naming the stations


def data(args: list[str]) -> int:
    """``tropobound data list`` and ``tropobound data fetch NAME [--from DIR]``; 0, or 1 with the error."""
    from tropobound import datasets
    from tropobound.errors import ConfigError

    if args[:1] == ["list"]:
        print(f"data cache: {datasets.cache_dir()}")
        for name, ds in datasets.DATASETS.items():
            state = "in the cache" if datasets.is_filled(name) else "not fetched"
            print(f"  {name}: {ds.title}; {len(ds.files)} files, {state}. License: {ds.license}")
        return 0
    if args[:1] != ["fetch"] or len(args) not in (2, 4) or (len(args) == 4 and args[2] != "--from"):
        print("tropobound data: give `list`, or `fetch NAME [--from DIR]`, e.g. tropobound data fetch suominet-arizona",
              file=sys.stderr)  # fmt: skip
        return 2
    try:
        if len(args) == 4:
            folder = datasets.from_copy(args[1], args[3])
        else:
            folder = datasets.fetch(args[1])
    except (ConfigError, InputError) as exc:
        print(f"tropobound data: {exc}", file=sys.stderr)
        return 1
    print(f"{args[1]}: {len(datasets.DATASETS[args[1]].files)} files, checksums verified, in {folder}")
    return 0


def export(args: list[str]) -> int:
    """``tropobound export [--format kalibr|vins|rtklib|json] [--dt S] [RUN_DIR]``: print the format; 0, or 1."""
    import argparse
    import json

    from tropobound.api import EXPORT_FORMATS
    from tropobound.api import export as export_run

    ap = argparse.ArgumentParser(prog="tropobound export", description="the bound in the form your filter reads")
    ap.add_argument("--format", choices=EXPORT_FORMATS, default="json")
    ap.add_argument("--dt", type=float, default=None, help="an interval (s) for the FOGM's discrete (phi, q)")
    ap.add_argument("run_dir", nargs="?", default=".")
    opts = ap.parse_args(args)
    imu = {"kalibr": True, "vins": True, "rtklib": False}.get(opts.format)
    try:
        if opts.dt is not None and not opts.dt > 0:
            raise InputError("--dt", f"must be a positive number of seconds, not {opts.dt}")
        res = export_run(opts.run_dir, dt=opts.dt, imu=imu)
        if imu and res["imu"] is None:
            raise InputError(Path(opts.run_dir) / "results/imu/model.json", "no IMU model: run `snakemake imu` first")
        if opts.format == "rtklib" and not res["troposphere"]:
            raise InputError(Path(opts.run_dir) / "results/model/fit.json", "no tropospheric model here")
    except InputError as exc:
        print(f"tropobound export: {exc}", file=sys.stderr)
        return 1
    if opts.format == "kalibr":
        print(res["imu"].kalibr, end="")
    elif opts.format == "vins":
        print(res["imu"].vins, end="")
    elif opts.format == "rtklib":
        for name, r in res["troposphere"].items():
            print(f"# run {name or '(default)'}\n{r.rtklib}", end="")
    else:
        out = {"troposphere": {k or "default": r.record for k, r in res["troposphere"].items()}}
        out["imu"] = res["imu"].record if res["imu"] else None
        print(json.dumps(out, indent=2))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run ``tropobound`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--version"]:
        from tropobound import __version__

        print(f"tropobound {__version__}")
        return 0
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        print(USAGE, file=sys.stdout if argv[:1] in (["-h"], ["--help"]) else sys.stderr)
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    cmd, rest = argv[0], argv[1:]
    if cmd == "run":
        status = _snakemake(rest)
        for line in model_summaries():
            print(line)
        return status
    if cmd == "monitor":
        return monitor(rest)
    if cmd == "data":
        return data(rest)
    if cmd == "export":
        return export(rest)
    if cmd == "report":
        path = rest.pop(0) if rest and not rest[0].startswith("-") else "results/report/report.html"
        return _snakemake(["--report", path, *rest])
    if not rest or rest[0].startswith("-"):
        print("tropobound rerun: give a station id, e.g. tropobound rerun S042", file=sys.stderr)
        return 2
    station, rest = rest[0], rest[1:]
    model = ""
    if rest[:1] == ["--model"] and len(rest) > 1:
        model, rest = rest[1], rest[2:]
    try:
        target = rerun_target(station, model)
    except InputError as exc:
        print(f"tropobound rerun: {exc}", file=sys.stderr)
        return 1
    print(f"tropobound rerun: station {station} is computed by {target}", flush=True)
    return _snakemake(["--forcerun", target, *rest], rerun=True)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
