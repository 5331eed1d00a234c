"""The ecCodes decoder pre-check of GRIB files, in a child process (issue 22).

On some corrupted messages ecCodes crashes the interpreter, which no ``except`` can catch,
so :func:`grib_check_messages` decodes every message in a child process first. This module
imports nothing heavy, so that :func:`start_grib_check` can start the child at the very
beginning of a command (``vairdata estimate``) and the check runs while the command imports
its libraries and reads the flight log; a file that passed is not checked again in the
same process. The child also reads each message's header keys (:func:`grib_header`) and
hands them to the read, which then does not scan the file's headers again (1 s for the
demo's 272 messages; the names of the variables, for an error message's inventory of the
file, are read only when one is raised).
"""

from __future__ import annotations

import inspect
import json
import logging
import os
import stat
from typing import Any

from vairdata.errors import InputError

PathType = str | os.PathLike[str]
log = logging.getLogger(__name__)

#: ECMWF paramId -> canonical variable (GRIB attribute ``GRIB_paramId``).
GRIB_PARAM_IDS: dict[int, str] = {131: "u", 132: "v", 130: "t", 129: "z", 156: "gh"}


def sniff_format(head: bytes) -> str | None:
    """``"netcdf"`` or ``"grib"`` from a file's first bytes (4096 of them), else ``None``."""
    if head.startswith(b"\x89HDF\r\n\x1a\n") or head[:4] in (b"CDF\x01", b"CDF\x02", b"CDF\x05"):
        return "netcdf"
    if b"GRIB" in head[:1024]:
        return "grib"
    return None


def grib_header(
    eccodes: Any, h: Any, known: dict[str, Any] | None = None, names: bool = True
) -> dict[str, Any]:
    """The header keys of GRIB message ``h`` that the read selects by, with its file offset.

    ``known``: keys already read from ``h`` (``paramId`` and ``shortName`` cost ecCodes
    about 1 ms each per message), taken as they are. ``names=False`` leaves out
    ``shortName``, which only the error messages' inventory of the file shows. The one
    definition: the read's own header scan calls it, and the pre-check's child runs its
    source (so it names no global and imports nothing).
    """
    known = {} if known is None else known
    d: dict[str, Any] = {}
    keys = ("paramId", "shortName", "typeOfLevel", "level", "gridType", "dataType")
    for key in keys if names else tuple(k for k in keys if k != "shortName"):
        if key in known:
            d[key] = known[key]
        else:
            d[key] = eccodes.codes_get(h, key) if eccodes.codes_is_defined(h, key) else None
    defined = eccodes.codes_is_defined(h, "number")
    d["number"] = int(eccodes.codes_get(h, "number")) if defined else 0
    d["offset"] = int(eccodes.codes_get(h, "offset"))
    d["edition"] = int(eccodes.codes_get(h, "edition"))
    for key in ("validityDate", "validityTime", "dataDate", "dataTime"):
        d[key] = int(eccodes.codes_get(h, key))
    return d


_GRIB_CHECK = """
import json
import sys
import eccodes

wanted = {int(p) for p in sys.argv[2].split(",")}
keys = ("edition", "paramId", "typeOfLevel", "totalLength")
level_keys = ("level", "dataDate", "dataTime", "endStep", "gridType")
grid_keys = ("Ni", "Nj", "jPointsAreConsecutive")
k = 0
headers = [] if "grib_header" in globals() else None
with open(sys.argv[1], "rb") as handle:
    while True:
        try:
            h = eccodes.codes_grib_new_from_file(handle)
        except Exception as exc:
            print(f"{k + 1}\\t{type(exc).__name__}: {exc}".splitlines()[0])
            sys.exit(3)
        if h is None:
            break
        k += 1
        try:
            got = {key: eccodes.codes_get(h, key) for key in keys}
            level_type, param = got["typeOfLevel"], got["paramId"]
            if headers is not None:
                try:  # a key the read cannot take: it scans the headers itself and reports it
                    headers.append(grib_header(eccodes, h, got, names=False))
                except Exception:
                    headers = None
            if level_type in ("isobaricInhPa", "isobaricInPa") and param in wanted:
                grid_type = eccodes.codes_get(h, "gridType")
                for key in level_keys:
                    eccodes.codes_get(h, key)
                values = eccodes.codes_get_double_array(h, "values")
                if grid_type in ("regular_ll", "regular_gg", "reduced_gg"):
                    n = int(eccodes.codes_get(h, "numberOfDataPoints"))
                    if grid_type != "reduced_gg":
                        for key in grid_keys:
                            eccodes.codes_get(h, key)
                        if int(eccodes.codes_get(h, "Ni")) * int(eccodes.codes_get(h, "Nj")) != n:
                            raise ValueError(f"{n} points for a Ni x Nj grid")
                    else:
                        if int(sum(eccodes.codes_get_array(h, "pl"))) != n:
                            raise ValueError(f"{n} points for the rows' pl")
                    for key, size in (("values", values.size), ("latitudes", None), ("longitudes", None)):
                        if size is None:
                            size = eccodes.codes_get_double_array(h, key).size
                        if size != n:
                            raise ValueError(f"{size} {key} for a {n}-point grid")
        except Exception as exc:
            print(f"{k}\\t{type(exc).__name__}: {exc}".splitlines()[0])
            sys.exit(3)
        finally:
            eccodes.codes_release(h)
try:  # a value JSON cannot carry: no headers, the read scans them itself
    print(json.dumps(headers))
except (TypeError, ValueError):
    print("null")
"""


#: GRIB files whose pre-check passed in this process, by identity (real path, device, inode,
#: size, modification time): a file is checked once per process, not once per read.
_GRIB_CHECKED: set[tuple[str, int, int, int, int]] = set()
#: Pre-checks started ahead of the read (:func:`start_grib_check`), by the same identity.
_GRIB_PENDING: dict[tuple[str, int, int, int, int], Any] = {}


def _grib_identity(path: PathType) -> tuple[str, int, int, int, int] | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (os.path.realpath(path), st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def _start_check_child(path: PathType) -> Any:
    import subprocess
    import sys

    ids = ",".join(str(p) for p in sorted(GRIB_PARAM_IDS))
    try:
        script = "from __future__ import annotations\n" + inspect.getsource(grib_header) + _GRIB_CHECK
    except (OSError, TypeError):  # no source at hand: the check alone, the read scans the headers
        script = _GRIB_CHECK
    return subprocess.Popen(
        [sys.executable, "-c", script, str(path), ids],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def start_grib_check(path: PathType | None) -> None:
    """Start the decoder pre-check of a GRIB forecast in a child process and return at once.

    The check (:func:`grib_check_messages`) then runs while the caller reads the flight
    log and loads the vehicle; the GRIB read waits for its verdict before ecCodes touches
    the file in this process. Does nothing for a path that is not a readable GRIB file
    (the read reports it) or that was already checked.
    """
    if path is None or not isinstance(path, (str, os.PathLike)):
        return
    try:  # only a regular file: opening a named pipe would block here (the read refuses it)
        if not stat.S_ISREG(os.stat(path).st_mode):
            return
    except OSError:
        return
    key = _grib_identity(path)
    if key is None or key in _GRIB_CHECKED or key in _GRIB_PENDING:
        return
    try:
        with open(path, "rb") as handle:
            if sniff_format(handle.read(4096)) != "grib":
                return
        _GRIB_PENDING[key] = _start_check_child(path)
    except OSError:
        return


def grib_check_messages(path: PathType) -> list[dict[str, Any]] | None:
    """Refuse a GRIB file with a corrupted message before cfgrib (or ecCodes here) sees it.

    On some corrupted messages ecCodes crashes the interpreter (a segmentation fault in
    the decoder, or a double free when cfgrib releases a handle it failed to set up),
    which no ``except`` can catch; found by fuzzing (tests/unit/test_fuzz_readers.py).
    So every message is first decoded in a child process: its identification keys and,
    for the isobaric u, v, t, z, gh messages, the grid and the values. A message that
    fails, or a decoder that dies, is an InputError naming the file. Costs one extra
    decode of the fields read (a child process and the values once more), once per file
    and process: a file that passed is not checked again unless it changes (path, inode,
    size or modification time), and :func:`start_grib_check` can start it ahead.

    Returns the child's :func:`grib_header` of every message (without ``shortName``), in
    file order, or ``None`` (already checked, no child, or a header the child could not
    read): then the caller reads the headers itself.
    """
    key = _grib_identity(path)
    if key is not None and key in _GRIB_CHECKED:
        return None
    child = _GRIB_PENDING.pop(key, None) if key is not None else None
    try:
        if child is None:
            child = _start_check_child(path)
        stdout, _ = child.communicate()
    except OSError as exc:  # cannot start a child: fall back to cfgrib's own checks
        log.debug("GRIB pre-check skipped (%s)", exc)
        return None
    if child.returncode == 0:
        if key is not None:
            _GRIB_CHECKED.add(key)
        try:
            headers = json.loads(stdout.strip().splitlines()[-1])
        except (ValueError, IndexError):
            return None
        return headers if isinstance(headers, list) else None
    if child.returncode == 3 and "\t" in stdout:
        number, detail = stdout.strip().split("\t", 1)
        raise InputError(f"corrupted GRIB message {number} ({detail})", path)
    how = f"signal {-child.returncode}" if child.returncode < 0 else f"status {child.returncode}"
    raise InputError(f"corrupted GRIB: the ecCodes decoder crashed on it ({how})", path)
