"""``run.compiling`` says "compiling the filter" from the cache of the driver about to run."""

from __future__ import annotations

import logging
from types import SimpleNamespace
from typing import Any

import pytest

from vairdata.estimation import run


class _NoCache:
    def _load_index(self) -> dict[Any, Any]:
        return {}


class _Cached:
    def _load_index(self) -> dict[Any, Any]:
        return {"a signature": "an entry"}


def _driver(signatures: list[str], cache: Any) -> Any:
    return SimpleNamespace(signatures=signatures, _cache=SimpleNamespace(_cache_file=cache))


@pytest.mark.parametrize(
    ("driver", "warns"),
    [
        (_driver([], _NoCache()), True),  # neither compiled in this process nor on disk
        (_driver([], _Cached()), False),  # on disk: loaded, not compiled
        (_driver(["(float64[:],)"], _NoCache()), False),  # compiled already in this process
    ],
)
def test_message_follows_the_driver(
    driver: Any, warns: bool, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.setattr(run, "_COMPILED", False)
    with caplog.at_level(logging.WARNING, logger="vairdata.estimation.run"), run.compiling(driver):
        pass
    assert any("compiling the filter" in r.getMessage() for r in caplog.records) == warns
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="vairdata.estimation.run"), run.compiling(driver):
        pass  # once per process
    assert not caplog.records
