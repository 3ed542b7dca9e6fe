"""The errors of reading and writing files, and the check of a file name."""

from __future__ import annotations

import errno
import os
from pathlib import Path
from typing import Any

__all__ = ["InvalidFileError", "LockedError", "PathLike", "Refused", "check_path", "os_error"]

PathLike = str | os.PathLike


class InvalidFileError(ValueError):
    """A file that cannot be loaded as what it claims to be: corrupt, edited or foreign.

    Parameters
    ----------
    path : str or os.PathLike
        The file; the message starts with it.
    reason : str
        What is wrong with it.
    """

    def __init__(self, path: PathLike, reason: str):
        self.path = str(path)
        self.reason = str(reason)
        super().__init__(f"cannot load {self.path!r}: {self.reason}")

    def __reduce__(self) -> tuple:
        return (type(self), (self.path, self.reason))


class LockedError(BlockingIOError):
    """Another writer holds the lock of a file (:func:`bayes_featsel.io.lock`).

    Attributes
    ----------
    filename : str
        The file.
    pid : int or None
        The holder's process id, as it recorded it in the lock file.
    lock_path : str
        The lock file.
    """

    pid: int | None = None
    lock_path: str | None = None


class Refused(ValueError):
    """What the inspection of a file refuses (re-raised as InvalidFileError, naming it)."""


def check_path(path: Any, name: str = "path") -> Path:
    """``path`` as a Path to a file (not a directory), or a clear error naming ``name``."""
    if not isinstance(path, str | os.PathLike):
        raise TypeError(f"{name} must be a str or os.PathLike, got {type(path).__name__}")
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{name} {str(path)!r} is a directory; give a file name")
    return path


def os_error(err: OSError, path: PathLike, what: str) -> OSError:
    """``err`` again, naming ``path`` (the errno and its class are kept)."""
    code = err.errno if err.errno is not None else errno.EIO
    return OSError(code, f"{err.strerror or err}{what}", str(path))  # the errno's subclass
