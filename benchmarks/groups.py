"""Bounds per group (bound.groups) on the default fleet and on SuomiNet 2015, beside the global model.

Runs the workflow (targets ``model/groups.json``) in temporary directories beside the project (so that the
SuomiNet config's ``../shared`` paths resolve), with latitude bands and with seasons, and prints one table
row per group: stations, units held out, sigma, tau, coverage requested and reached, and whether the group
was offered the global bound. SuomiNet 2015 is skipped when ``../shared`` is absent.

Run:  .venv/bin/python benchmarks/groups.py
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from timing import stamp  # benchmarks/timing.py

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "tests" / "unit" / "stages"))  # test_groups.two_populations

from conftest import snakemake_command  # noqa: E402

SHARED = ROOT.parent / "shared" / "data" / "suominet_arizona"
GROUPS = {"latitude": "{by: latitude}", "season": "{by: season}", "region": "{by: column, column: region}"}
TWO = "window: {T1_s: 21600, T2_s: 43200}\n"


def run(name: str, configfile: Path | None, targets: list[str], by: str) -> list[tuple[str, dict]]:
    """One workflow run in a fresh directory beside the project; the groups.json of each target."""
    d = Path(tempfile.mkdtemp(prefix=f"groups_{name}_", dir=ROOT.parent))
    try:
        extra = ""
        if name == "two":  # the dry and wet fleet of tests/unit/stages/test_groups.py
            from test_groups import two_populations

            two_populations(seed=1).to_netcdf(d / "fleet.nc")
            extra = TWO + f"residuals: {d / 'fleet.nc'}\n"
        (d / "groups.yaml").write_text(extra + f"bound:\n  groups: {GROUPS[by]}\n")
        configs = ["--configfile", *([str(configfile)] if configfile else []), str(d / "groups.yaml")]
        cmd = snakemake_command(d, *targets, *configs)
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        return [(t.split("/")[1] if t.count("/") > 2 else "", json.loads((d / t).read_text())) for t in targets]
    finally:
        shutil.rmtree(d, ignore_errors=True)


def main() -> None:
    print(stamp(__file__))
    print(
        "| data | groups | group | stations | units held out | sigma (cm) | tau (h) | coverage requested, reached |"
        " offered |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    cases = [("default fleet", None, ["results/model/groups.json"], ("latitude", "season"))]
    if SHARED.exists():
        sn = ["results/mops/model/groups.json", "results/gpt2w/model/groups.json"]
        cases.append(("SuomiNet 2015", ROOT / "config" / "suominet.yaml", sn, ("latitude", "season")))
    cases.append(("two populations", None, ["results/model/groups.json"], ("region",)))
    for data, configfile, targets, kinds in cases:
        for by in kinds:
            for model, rows in run(data.split()[0], configfile, targets, by):
                label = f"{data} {model.upper()}".strip()
                for r in rows:
                    offered = "global" if r["kind"] == "global" else ("global (fallback)" if r["fallback"] else "own")
                    print(
                        f"| {label} | {by} | {r['name']} | {len(r['stations'])} | {r['n_units']} {r['held_out']} | "
                        f"{100 * r['sigma_m']:.2f} | {r['tau_s'] / 3600:.2f} | {r['coverage_requested']:g}, "
                        f"{r['coverage_reached']:.3f} | {offered} |"
                    )


if __name__ == "__main__":
    main()
