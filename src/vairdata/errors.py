"""Exceptions with the contract's exit codes.

Bad input is an :class:`InputError`: the command line prints its one-line message
(naming the file and the field) and exits with status 2. Anything else exits 1.
"""

from __future__ import annotations

from os import PathLike


class VairdataError(Exception):
    """Base class of vairdata's own errors (exit status 1 at the command line)."""

    exit_code = 1


class InputError(VairdataError, ValueError):
    """Bad user input: a file, a field or a value that cannot be used (exit status 2).

    Parameters
    ----------
    message
        What is wrong, in one line.
    path
        The file the problem is in, if any.
    field
        The variable, column, key or element that is wrong, if any.
    """

    exit_code = 2

    def __init__(
        self, message: str, path: str | PathLike[str] | None = None, field: str | None = None
    ) -> None:
        self.path = None if path is None else str(path)
        self.field = field
        self.reason = message
        parts = []
        if self.path is not None:
            parts.append(self.path)
        if field is not None:
            parts.append(f"'{field}'")
        prefix = ": ".join(parts)
        super().__init__(f"{prefix}: {message}" if prefix else message)


class OutputExistsError(InputError):
    """An output would overwrite an existing file and ``--force`` was not given."""
