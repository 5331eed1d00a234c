"""Run the ``vairdata`` command line in the test process and return its exit status."""

from __future__ import annotations

from vairdata.cli.main import main


def run(args: list[str]) -> int:
    """``vairdata ARGS...``'s exit status (0 when it returns without ``SystemExit``)."""
    try:
        main(args)
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0
