#!/usr/bin/env python3
"""Set-up and entry point: `python3 dev.py run` (the workflow) and `python3 dev.py test` (the tests).

Needs only Python 3.11+. Creates `.venv/` beside this file, installs the
package with its dependencies from PyPI (again whenever pyproject.toml
changes), then runs `snakemake` or `pytest` inside it. Extra arguments are
passed on, e.g. `python3 dev.py run -n` (a dry run) or
`python3 dev.py test -k bound`. `python3 dev.py test --fast` is the fast lane: the unit tests
without the workflow runs and the slow Monte Carlo checks (pytest -m "not workflow and not slow").
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
STAMP = VENV / ".tropobound-installed"


def _fingerprint() -> str:
    return hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()


def ensure_env() -> None:
    """Create ``.venv/``; install the package with its test, cluster and docs extras (again when pyproject changes)."""
    if sys.version_info < (3, 11):  # noqa: UP036 (dev.py runs under any python3 to say so)
        sys.exit(f"tropobound needs Python 3.11 or newer; this is {sys.version.split()[0]}")
    if not (BIN / "python").exists():
        print(f"creating {VENV}", flush=True)
        venv.create(VENV, with_pip=True)
    if not STAMP.exists() or STAMP.read_text() != _fingerprint():
        pip = [str(BIN / "python"), "-m", "pip", "install", "--disable-pip-version-check", "-q"]
        subprocess.run(pip + ["--upgrade", "pip"], check=True)
        print("installing tropobound and its dependencies into .venv", flush=True)
        subprocess.run(pip + ["-e", f"{ROOT}[test,cluster,docs]"], check=True)
        STAMP.write_text(_fingerprint())


def main(argv: list[str]) -> int:
    """Run ``run`` (the workflow), ``test`` (the tests) or ``env`` (the set-up alone); return the exit status."""
    if not argv or argv[0] not in ("run", "test", "env"):
        print(__doc__)
        return 2
    ensure_env()
    cmd, rest = argv[0], argv[1:]
    if cmd == "run":
        args = [str(BIN / "snakemake"), "--snakefile", str(ROOT / "Snakefile")]
        if not any(a.startswith(("--cores", "-c", "--jobs", "-j")) for a in rest):
            args += ["--cores", "2"]
        status = subprocess.call(args + rest, cwd=ROOT)
        if "-n" not in rest and "--dry-run" not in rest:  # the models' coverage claims, as `tropobound run` ends
            code = "from tropobound.cli import model_summaries; print(*model_summaries(), sep='\\n')"
            subprocess.call([str(BIN / "python"), "-c", code], cwd=ROOT)
        return status
    if cmd == "test":
        if "--fast" in rest:
            rest = [a for a in rest if a != "--fast"] + ["-m", "not workflow and not slow"]
        return subprocess.call([str(BIN / "python"), "-m", "pytest", *rest], cwd=ROOT)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
