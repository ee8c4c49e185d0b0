"""The repository's Python passes `ruff check` (rules and line length: ruff.toml at the top)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYTHON = ('conftest.py', 'pgde_ws/src', 'tests', 'tools', 'lab/scripts')


def test_ruff_finds_nothing():
    out = subprocess.run([sys.executable, '-m', 'ruff', 'check', '--no-cache', '--output-format', 'concise', *PYTHON],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
