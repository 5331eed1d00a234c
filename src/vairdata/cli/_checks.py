"""Checks of command-line inputs done before any work (docs/reliability.md, "Other inputs").

* Inputs are regular files: a named pipe, a device (``/dev/zero``) or a process
  substitution (``<(cat f)``, a pipe) is refused at once, instead of hanging or reading
  until memory runs out.
* ``--t0`` is ISO 8601 (``2007-02-24T10:00:00Z``, a date, an offset): ``now``, ``today``
  or a bare number are refused, so that two runs of the same command agree.
* A dask scheduler address is ``[tcp|tls|ucx|ws|wss://]host:port``.
"""

from __future__ import annotations

import math
import os
import re
import stat
from pathlib import Path

from vairdata.errors import InputError

_ISO = re.compile(
    r"^\d{4}-\d{2}-\d{2}"
    r"(?:[T ]\d{2}:\d{2}(?::\d{2}(?:[.,]\d{1,9})?)?)?"
    r"(?:Z|[+-]\d{2}(?::?\d{2})?)?$"
)
_ADDRESS = re.compile(
    r"^(?:(?P<scheme>tcp|tls|ucx|ws|wss)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9._-]*[A-Za-z0-9])?)"
    r":(?P<port>\d{1,5})$"
)


def input_file(path: str | os.PathLike[str] | None, field: str | None = None) -> None:
    """Refuse an existing input that is not a regular file (a missing one is the reader's to name)."""
    if path is None:
        return
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return
    if stat.S_ISDIR(st.st_mode):
        raise InputError("is a folder, not a file", path, field)
    if not stat.S_ISREG(st.st_mode):
        raise InputError("not a regular file (a pipe, a device or a process substitution): "
                         "give a file", path, field)  # fmt: skip


def iso_t0(t0: str | None, flight: str | os.PathLike[str]) -> None:
    """Refuse a ``--t0`` that is not an ISO 8601 date/time."""
    if t0 is None:
        return
    text = t0.strip()
    if not _ISO.match(text):
        raise InputError(f"--t0 {t0!r} is not ISO 8601 UTC (e.g. 2007-02-24T10:00:00Z)", flight, "time")
    import pandas as pd

    try:
        pd.Timestamp(text)
    except (ValueError, OverflowError) as exc:
        raise InputError(f"--t0 {t0!r} is not a valid date ({exc})", flight, "time") from None


def scheduler_address(address: str | None) -> None:
    """Refuse a dask scheduler address that is not ``[scheme://]host:port``."""
    if address is None:
        return
    m = _ADDRESS.match(address.strip())
    if m is None or not 0 < int(m.group("port")) < 65536:
        raise InputError("not a dask scheduler address (expected tcp://host:port, e.g. tcp://10.0.0.5:8786)",
                         address, "--scheduler")  # fmt: skip


def finite_option(value: float, name: str) -> None:
    """Refuse a NaN or infinite option value."""
    if not math.isfinite(value):
        raise InputError(f"must be a finite number, got {value}", None, name)


def is_path(text: str) -> bool:
    """Whether a vehicle/scenario argument names an existing file rather than a built-in name."""
    return Path(text).exists()
