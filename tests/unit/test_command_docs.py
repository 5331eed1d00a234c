"""The per-command pages in docs/ are the commands' current --help (change indication)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_command_pages_are_up_to_date() -> None:
    # A fresh interpreter: help formatting must not depend on what other tests left behind
    # (click.testing, for one, changes click's global help width while it runs).
    result = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "make_command_docs.py"), "--check"],
        capture_output=True,
        text=True,
        timeout=120,
        env={"PATH": "/usr/bin:/bin", "COLUMNS": "100"},
    )
    assert result.returncode == 0, result.stdout + result.stderr
