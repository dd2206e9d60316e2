"""The code is clean under the project's ruff configuration (lint and format) and snakefmt."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

BIN = Path(sys.executable).parent


@pytest.mark.parametrize(
    "cmd",
    [
        ["ruff", "check", "--no-cache", "."],
        ["ruff", "format", "--check", "--no-cache", "."],
        ["snakefmt", "--check", "Snakefile", "workflow/rules"],
    ],
)
def test_clean(cmd):
    tool = BIN / cmd[0]
    if not tool.exists():
        pytest.skip(f"{cmd[0]} is not installed (it is in the [test] extras)")
    res = subprocess.run([str(tool), *cmd[1:]], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
