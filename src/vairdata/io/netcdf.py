"""NetCDF files of time series: the time convention and atomic writes.

In memory a time series is an :class:`xarray.Dataset` whose coordinate ``time`` is
float64 seconds since ``ds.attrs["time_origin"]`` (ISO 8601 UTC, ``...Z``). In a file,
``time`` carries CF units ``seconds since <origin>``, so CF tools decode it to dates.

Outputs are written to a temporary file in the target directory and renamed into
place: a failure never leaves a half-written file, and an existing file is only
replaced when ``force`` is given.

Reliability of writes (docs/reliability.md, "Signals and a failing disk"):

* :func:`check_output` validates an output path without touching the disk (nothing is
  created for a run that fails validation): no control character in the name, no
  existing file without ``force``, not a folder, the nearest existing folder writable.
* SIGINT and SIGTERM arriving while a temporary file is written are held until the
  write returns (an interrupt inside the NetCDF library deadlocked on xarray's file
  lock), then the temporary is removed and the signal acts.
* A full disk, a read-only folder or any other ``OSError`` while writing is a
  :class:`WriteError` (exit status 2): one line naming the path and the cause; the
  temporary and any folder created for it are removed.
* :func:`output_group` makes several outputs appear together or not at all (``simulate``).
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import json
import os
import re
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from vairdata.errors import InputError, OutputExistsError

_SINCE = re.compile(r"^\s*(seconds?|s|secs?)\s+since\s+(.+?)\s*$", re.IGNORECASE)


def iso_utc(timestamp: pd.Timestamp | np.datetime64 | str) -> str:
    """``YYYY-MM-DDTHH:MM:SS[.ffffff]Z`` of a UTC instant."""
    ts = pd.Timestamp(timestamp)
    if ts.tzinfo is not None:
        ts = ts.tz_convert("UTC").tz_localize(None)
    text = ts.strftime("%Y-%m-%dT%H:%M:%S")
    if ts.microsecond:
        text += f".{ts.microsecond:06d}"
    return text + "Z"


def parse_time_origin(units: str, path: str | os.PathLike[str] | None = None) -> pd.Timestamp:
    """UTC origin of CF time units ``seconds since <ISO 8601>`` (naive, UTC)."""
    match = _SINCE.match(units)
    if not match:
        raise InputError(f"time units {units!r} are not 'seconds since <ISO 8601 UTC>'", path, "time")
    try:
        ts = pd.Timestamp(match.group(2).replace(" UTC", "").replace("UTC", ""))
    except (ValueError, TypeError) as exc:
        raise InputError(f"cannot read the time origin in {units!r}", path, "time") from exc
    if ts.tzinfo is not None:
        ts = ts.tz_convert("UTC").tz_localize(None)
    return ts


def time_origin(ds: xr.Dataset) -> pd.Timestamp:
    """The UTC origin of an in-memory time series."""
    return parse_time_origin(f"seconds since {ds.attrs['time_origin']}")


def absolute_time(ds: xr.Dataset) -> np.ndarray:
    """``datetime64[ns]`` UTC of each sample of an in-memory time series."""
    origin = time_origin(ds).to_datetime64().astype("datetime64[ns]")
    return origin + np.round(np.asarray(ds["time"].values, dtype=float) * 1e9).astype("timedelta64[ns]")


def open_netcdf(path: str | os.PathLike[str], **kwargs: Any) -> xr.Dataset:
    """``xr.open_dataset`` with the netCDF4 engine first, then xarray's own guess.

    Guessing the engine loads every installed xarray backend, cfgrib and ecCodes among
    them (0.7 s of import for a NetCDF file); a file netCDF4 cannot open still goes
    through the guess, as before.
    """
    try:
        return xr.open_dataset(path, engine="netcdf4", **kwargs)
    except Exception:  # netCDF4/HDF5 raise many kinds: let the guess decide and report
        return xr.open_dataset(path, **kwargs)


def open_time_series(path: str | os.PathLike[str]) -> xr.Dataset:
    """Open a NetCDF time series into memory with ``time`` in seconds since its origin.

    Raises
    ------
    InputError
        The file does not exist, is not NetCDF, or has no usable ``time``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("no such file", path)
    try:
        with open_netcdf(path, decode_times=False) as ds:
            ds = ds.load()
    except Exception as exc:  # netCDF4/HDF5 raise many kinds; all mean "not a readable NetCDF"
        raise InputError(f"not a readable NetCDF file ({type(exc).__name__})", path) from exc
    if "time" not in ds.variables:
        raise InputError("missing variable", path, "time")
    units = ds["time"].attrs.get("units")
    if units is None:
        raise InputError("no 'units' attribute (expected 'seconds since <ISO 8601 UTC>')", path, "time")
    origin = parse_time_origin(str(units), path)
    ds["time"] = ("time", np.asarray(ds["time"].values, dtype=float), {"units": "s"})
    ds.attrs["time_origin"] = iso_utc(origin)
    return ds


def encode_for_file(ds: xr.Dataset) -> xr.Dataset:
    """Copy of ``ds`` with CF time units from ``attrs['time_origin']``."""
    out = ds.copy()
    if "time" in out.coords and "time_origin" in out.attrs:
        out["time"] = out["time"].assign_attrs(
            units=f"seconds since {out.attrs['time_origin']}", standard_name="time", calendar="standard"
        )
    return out


def _umask_mode() -> int:
    """File mode a normal ``open`` would give (mkstemp makes 0600 files)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


class WriteError(InputError):
    """An output cannot be written (disk full, read-only folder ...): exit status 2."""


_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def _shown(path: Path) -> str:
    """``path`` on one line (control characters escaped)."""
    return _CONTROL.sub(lambda m: repr(m.group())[1:-1], str(path))


def _nearest_existing(path: Path) -> Path:
    p = path.absolute().parent
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_output(path: str | os.PathLike[str], force: bool = False) -> Path:
    """Validate an output path without creating anything.

    Raises
    ------
    OutputExistsError
        ``path`` exists and ``force`` is not set.
    InputError
        The name holds a control character (a newline ...), ``path`` is a folder, a parent
        is a file, or the folder it would be written in is not writable (read-only, no
        permission).
    """
    path = Path(path)
    if _CONTROL.search(str(path)):
        raise InputError("the output name contains a control character (a newline?); choose another name",
                         _shown(path), None)  # fmt: skip
    if path.is_dir():
        raise InputError("is a folder, not a file", path, None)
    if path.exists() and not force:
        raise OutputExistsError("exists; not overwritten (use --force to replace it)", path)
    base = _nearest_existing(path)
    if not base.is_dir():
        raise InputError(f"cannot create the output folder: {str(base)!r} is not a folder", path, None)
    if not os.access(base, os.W_OK | os.X_OK):
        why = "read-only file system" if _read_only(base) else "permission denied"
        raise InputError(f"cannot write in the folder {str(base)!r}: {why}", path, None)
    return path


def _read_only(folder: Path) -> bool:
    try:
        return bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
    except OSError:  # pragma: no cover
        return False


def check_can_write(path: str | os.PathLike[str], force: bool = False) -> Path:
    """:func:`check_output`, then create the missing parent folders.

    Prefer :func:`check_output` before a computation: this one creates folders.
    """
    path = check_output(path, force)
    created = _make_parents(path)
    group = _GROUP.get()
    if group is not None:
        group.created.extend(created)
    return path


def _make_parents(path: Path) -> list[Path]:
    """Create the missing parents of ``path``; returns the folders created (outermost first)."""
    missing = []
    p = path.absolute().parent
    while not p.exists():
        missing.append(p)
        p = p.parent
    missing.reverse()
    try:
        for folder in missing:
            folder.mkdir(exist_ok=True)
    except OSError as exc:
        _remove_folders(missing)
        raise _write_error(exc, path) from None
    return missing


def _remove_folders(folders: list[Path]) -> None:
    for folder in reversed(folders):
        with contextlib.suppress(OSError):
            folder.rmdir()  # only if still empty


def _write_error(exc: BaseException, path: Path, need_bytes: int = 0) -> WriteError:
    """One line for a failed write: the path and the cause."""
    code = getattr(exc, "errno", None)
    if code is None and isinstance(exc, RuntimeError | OSError) and _disk_full(path, need_bytes):
        code = errno.ENOSPC  # netCDF4/HDF5 report a full disk as "NetCDF: HDF error"
    causes = {
        errno.ENOSPC: "no space left on device (the disk is full)",
        errno.EDQUOT: "disk quota exceeded",
        errno.EROFS: "read-only file system",
        errno.EACCES: "permission denied",
        errno.EPERM: "permission denied",
        errno.ENOENT: "the folder does not exist (removed while writing?)",
        errno.ENOTDIR: "a parent is not a folder",
        errno.ENAMETOOLONG: "the name is too long",
        errno.EIO: "input/output error",
    }
    if code in causes:
        cause = causes[code]
    else:
        text = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
        cause = _CONTROL.sub(" ", str(text))
    return WriteError(f"cannot write: {cause}; nothing written", _shown(path), None)


def _disk_full(path: Path, need_bytes: int) -> bool:
    try:
        st = os.statvfs(_nearest_existing(path))
    except OSError:  # pragma: no cover
        return False
    return st.f_bavail * st.f_frsize < max(need_bytes, 0) + 1024 * 1024


# ------------------------------------------------------------------ signals
class _Held(BaseException):
    """A signal held during a write whose handler is the default (terminate) one."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


_HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM during the block, then act on the first one received.

    Only in the main thread (elsewhere signals are not delivered to Python). A signal
    with a Python handler is handled as it would have been (KeyboardInterrupt ...); one
    with the default action raises :class:`_Held`, so that the caller can clean up before
    :func:`_redeliver` ends the process with it.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        received.append(signum)

    old: dict[int, Any] = {int(s): signal.signal(s, hold) for s in _HELD_SIGNALS}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        if received:
            signum = received[0]
            handler = old[signum]
            if callable(handler):
                handler(signum, None)  # e.g. KeyboardInterrupt, or the CLI's SIGTERM handler
            elif handler != signal.SIG_IGN:
                raise _Held(signum)


def _redeliver(exc: BaseException) -> None:
    if isinstance(exc, _Held):
        signal.raise_signal(exc.signum)  # the default action, now that nothing is left behind


# ------------------------------------------------------------------ groups of outputs
@dataclass
class _Group:
    pending: list[tuple[Path, Path]] = field(default_factory=list)  # (temporary, destination)
    created: list[Path] = field(default_factory=list)


_GROUP: contextvars.ContextVar[_Group | None] = contextvars.ContextVar("vairdata_output_group", default=None)


@contextlib.contextmanager
def output_group() -> Iterator[None]:
    """Outputs written by :func:`write_atomic` inside the block appear together at its end.

    Each is written to its temporary file as usual; the renames wait for the block to
    finish. If the block fails (an error, SIGINT, SIGTERM, a full disk), every temporary
    and every folder created for them is removed: no partial set of outputs.
    """
    if _GROUP.get() is not None:  # nested: the outer group decides
        yield
        return
    group = _Group()
    token = _GROUP.set(group)
    try:
        try:
            yield
            with signals_held():  # the renames are not interrupted half-way
                while group.pending:
                    tmp, dest = group.pending[0]
                    os.replace(tmp, dest)
                    group.pending.pop(0)
        except BaseException as exc:
            for tmp, _dest in group.pending:
                tmp.unlink(missing_ok=True)
            _remove_folders(group.created)
            _redeliver(exc)
            raise
    finally:
        _GROUP.reset(token)


# ------------------------------------------------------------------ writers
def write_netcdf_atomic(ds: xr.Dataset, path: str | os.PathLike[str], force: bool = False) -> Path:
    """Write ``ds`` to NetCDF-4 at ``path`` atomically (temporary file, then rename).

    Parameters
    ----------
    ds
        In-memory time series (or any dataset).
    path
        Destination; its missing folders are created (after the computation, never for a
        run that fails validation) and removed again if the write fails.
    force
        Replace an existing file.
    """
    encoded = encode_for_file(ds)
    return write_atomic(
        path, lambda tmp: encoded.to_netcdf(tmp, engine="netcdf4", format="NETCDF4"), force,
        need_bytes=int(encoded.nbytes),
    )  # fmt: skip


def write_atomic(
    path: str | os.PathLike[str], write: Callable[[Path], object], force: bool = False, need_bytes: int = 0
) -> Path:
    """Run ``write(tmp)`` on a temporary file beside ``path``, then rename it into place.

    The temporary file is removed if ``write`` fails; ``path`` is never half-written and
    an existing ``path`` is only replaced with ``force``. The file gets the mode a plain
    ``open`` would give (``mkstemp`` makes 0600 files). SIGINT/SIGTERM are held during
    the write (:func:`signals_held`); an ``OSError`` (or the NetCDF library's report of
    a full disk) becomes a :class:`WriteError` naming the path and the cause.
    ``need_bytes`` (an estimate of the file's size) helps tell a full disk.
    """
    path = check_output(path, force)
    group = _GROUP.get()
    created = _make_parents(path)
    if group is not None:
        group.created.extend(created)
    tmp: Path | None = None
    try:
        try:
            fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            os.close(fd)
            tmp = Path(name)
            with signals_held():  # a signal received meanwhile acts here, before the rename
                write(tmp)
                os.chmod(tmp, _umask_mode())
            if group is None:
                os.replace(tmp, path)
            else:
                group.pending.append((tmp, path))
        except (OSError, RuntimeError) as exc:
            if isinstance(exc, InputError):
                raise
            if isinstance(exc, RuntimeError) and not isinstance(exc, OSError) and not _looks_io(exc):
                raise
            raise _write_error(exc, path, need_bytes) from None
    except BaseException as exc:
        if tmp is not None and (group is None or (tmp, path) not in group.pending):
            tmp.unlink(missing_ok=True)
        if group is None:
            _remove_folders(created)
            _redeliver(exc)
        raise
    return path


def _looks_io(exc: RuntimeError) -> bool:
    """Whether a RuntimeError from a file library is an I/O failure (netCDF4: 'NetCDF: HDF error')."""
    text = str(exc)
    return "NetCDF" in text or "HDF" in text or "Errno" in text


def write_bytes_atomic(data: bytes, path: str | os.PathLike[str], force: bool = False) -> Path:
    """Write raw bytes atomically (same rules as :func:`write_atomic`)."""
    return write_atomic(path, lambda tmp: tmp.write_bytes(data), force)


def json_safe(obj: object) -> object:
    """``obj`` with non-finite floats replaced by ``None`` (strict JSON has no NaN)."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def write_json_atomic(obj: object, path: str | os.PathLike[str], force: bool = False) -> Path:
    """Write ``obj`` as indented strict JSON, atomically."""
    text = json.dumps(json_safe(obj), indent=2, allow_nan=False) + "\n"
    return write_atomic(path, lambda tmp: tmp.write_text(text), force)
