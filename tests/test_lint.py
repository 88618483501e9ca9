"""The repository passes its lint config (pyproject.toml: 99 columns, single quotes, one
import per line, sorted imports, bounded complexity)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_passes():
    run = subprocess.run([sys.executable, '-m', 'ruff', 'check', 'ros_ws/src', 'scripts',
                          'tests'], cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
