"""An advisory lock, one writer at a time on a file: ``flock`` on ``<file>.lock``."""

from __future__ import annotations

import contextlib
import errno
import os
from collections.abc import Iterator
from pathlib import Path

from bayes_featsel.io.errors import LockedError, PathLike, check_path, os_error

try:  # POSIX
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = ["lock", "lock_path"]


def lock_path(path: PathLike) -> Path:
    """The sidecar lock file of ``path``: ``<path>.lock``."""
    path = Path(path)
    return path.with_name(path.name + ".lock")


def _holder(fd: int) -> int | None:
    with contextlib.suppress(OSError, ValueError):
        text = os.pread(fd, 32, 0).decode("ascii").strip()
        if text.isdigit():
            return int(text)
    return None


@contextlib.contextmanager
def lock(path: PathLike) -> Iterator[Path]:
    """Hold the advisory lock of ``path`` (one writer at a time), or fail at once.

    The lock is an exclusive ``fcntl.flock`` on the sidecar ``<path>.lock`` (created when
    missing, and left in place: removing it would race with the next holder), taken
    without waiting; the holder writes its pid into it.  The operating system releases the
    lock when the holder exits, however it exits.  Advisory: it binds only writers that
    take it (``run_online`` does); it may not work on network file systems.

    Parameters
    ----------
    path : str or os.PathLike
        The file to guard.

    Yields
    ------
    Path
        The lock file.

    Raises
    ------
    LockedError
        Another holder has it; the message names ``path`` and the holder's pid.
    OSError
        The lock file cannot be created (naming it).
    """
    path = check_path(path)
    sidecar = lock_path(path)
    if fcntl is None:  # pragma: no cover - Windows
        raise OSError(errno.ENOTSUP, "advisory locks need fcntl (POSIX)", str(sidecar))
    try:
        fd = os.open(sidecar, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as err:
        raise os_error(err, sidecar, f" (cannot open the lock file of {str(path)!r})") from err
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            if err.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise os_error(err, sidecar, " (cannot lock it)") from err
            pid = _holder(fd)
            who = f"process {pid}" if pid is not None else "another process"
            locked = LockedError(
                errno.EWOULDBLOCK,
                f"in use: {who} holds its lock {str(sidecar)!r} (one writer at a time; "
                "wait for it to finish, or use another file)",
                str(path),
            )
            locked.pid, locked.lock_path = pid, str(sidecar)
            raise locked from None
        with contextlib.suppress(OSError):  # informational only: a full disk may refuse it
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        try:
            yield sidecar
        finally:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)  # still holding the lock: no stale pid for the next one
    finally:
        os.close(fd)  # releases the lock
