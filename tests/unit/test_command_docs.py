"""The per-command pages in docs/ are the commands' current --help (change indication)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_command_pages_are_up_to_date() -> None:
    spec = importlib.util.spec_from_file_location(
        "make_command_docs", ROOT / "scripts" / "make_command_docs.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_command_docs"] = module
    spec.loader.exec_module(module)
    stale = [
        str(path.relative_to(ROOT))
        for path, text in module.render().items()
        if not path.is_file() or path.read_text() != text
    ]
    assert not stale, f"out of date (run scripts/make_command_docs.py): {stale}"
