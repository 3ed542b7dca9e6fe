"""Atomic writes: a temporary file beside the destination, flushed, then renamed onto it.

A reader, or a process killed at any point, sees the previous file or the new one, never a
half-written one.  A write that fails (a full disk, a file-size limit) is an ``OSError``
naming the file; the previous file is intact and the process goes on.  A write killed
mid-way may leave a temporary file ``.<name>.XXXXXXXX.tmp`` beside the destination; it is
never read, and :func:`remove_orphans` deletes those of one destination.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bayes_featsel.io.errors import PathLike, check_path, os_error

__all__ = ["remove_orphans", "write_atomic", "write_bytes"]

#: Names of the temporary files of a write (tempfile.mkstemp's 8 random characters).
_TMP_RANDOM = r"[a-z0-9_]{8}"


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _fsync_folder(folder: Path) -> None:
    with contextlib.suppress(OSError):  # make the rename itself durable
        dir_fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


def _folder(path: Path) -> Path:
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ValueError(f"path: folder {str(folder)!r} does not exist")
    return folder


_NOT_WRITTEN = " (it was not written; the previous file, if any, is intact)"


def _temporary_beside(path: PathLike) -> tuple[Path, Path, int, str]:
    """(path, its folder, fd, name) of a new temporary file beside ``path``."""
    path = check_path(path)
    folder = _folder(path)
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as err:
        raise os_error(err, path, _NOT_WRITTEN) from err
    return path, folder, fd, tmp_name


def write_bytes(path: PathLike, data: bytes | bytearray | memoryview) -> Path:
    """Write ``data`` as the whole file ``path``, atomically, with plain os calls.

    The bytes go to a temporary file beside ``path`` (``os.write`` until all are written),
    which is flushed (``fsync``) and renamed onto ``path``; then the folder is flushed.

    Parameters
    ----------
    path : str or os.PathLike
        Destination; its folder must exist.
    data : bytes-like
        The file's content.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OSError
        Any failure (a full disk: ``ENOSPC``; a file-size limit: ``EFBIG``), with the errno
        kept and ``filename`` the destination.  The temporary file is removed and ``path``
        is untouched.
    """
    path, folder, fd, tmp_name = _temporary_beside(path)
    try:
        try:
            view = memoryview(data).cast("B")
            while view:
                written = os.write(fd, view)
                if written <= 0:  # pragma: no cover - POSIX raises instead
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                view = view[written:]
            os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp_name, path)
    except BaseException as err:
        with contextlib.suppress(OSError):
            os.unlink(tmp_name)
        if isinstance(err, OSError):
            raise os_error(err, path, _NOT_WRITTEN) from err
        raise
    _fsync_folder(folder)
    return path


def write_atomic(path: PathLike, write: Callable[[Path], Any]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it onto ``path``.

    The temporary file is flushed to disk (``fsync``) before ``os.replace``; if ``write``
    raises, it is removed and ``path`` is untouched.  (netCDF files are written with
    :func:`write_bytes` instead, so that no HDF5 call touches the disk.)

    Parameters
    ----------
    path : str or os.PathLike
        Destination; its folder must exist.
    write : callable
        Writes the whole file to the path it is given.

    Returns
    -------
    Path
        ``path``.
    """
    path, folder, fd, tmp_name = _temporary_beside(path)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException as err:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(err, OSError) and err.filename is None:
            raise os_error(err, path, _NOT_WRITTEN) from err
        raise
    _fsync_folder(folder)
    return path


def remove_orphans(path: PathLike) -> list[Path]:
    """Delete the temporary files that killed writes of ``path`` left beside it.

    Only names of the form ``.<name>.XXXXXXXX.tmp`` (this module's temporary files of
    ``path`` itself) are removed; call it while no other process writes ``path``
    (under :func:`lock`).

    Parameters
    ----------
    path : str or os.PathLike
        The destination whose orphans to remove.

    Returns
    -------
    list of Path
        The files removed.
    """
    path = check_path(path)
    folder = path.parent if str(path.parent) else Path(".")
    pattern = re.compile(rf"\.{re.escape(path.name)}\.{_TMP_RANDOM}\.tmp")
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        if pattern.fullmatch(name):
            tmp = folder / name
            with contextlib.suppress(OSError):
                if tmp.is_file() or tmp.is_symlink():
                    tmp.unlink()
                    removed.append(tmp)
    return removed
