"""Finished runs kept on disk, so that an interrupted experiment resumes where it stopped.

An :class:`~bayes_featsel.experiments.runner.Executor` with a store saves each run's
``xr.Dataset`` as it finishes, one checked file per run (format :data:`FORMAT`: the
checksummed header, an atomic write; docs/file_format.md, "Kept runs").  A file is named
by a digest of the run's key, and it records the key itself: the run function and its
keyword arguments (the seed among them) as canonical JSON.  A rerun reuses a file only when
it reads cleanly and holds the same key; anything else is computed again (and overwritten).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import xarray as xr

__all__ = ["FORMAT", "FORMAT_VERSION", "RunStore", "run_key"]

#: The attribute of a stored run that holds its key.
KEY_ATTR = "run_key"
#: The checked-file format of a kept run, and its version.
FORMAT, FORMAT_VERSION = "bayes_featsel.run", 1


def run_key(fn: Callable[..., Any], kwargs: dict[str, Any]) -> str:
    """The run's identity: ``module.qualname`` of ``fn`` and its arguments, canonical JSON."""
    name = f"{fn.__module__}.{fn.__qualname__}"
    return json.dumps({"fn": name, "kwargs": kwargs}, sort_keys=True, default=repr)


class RunStore:
    """A folder of finished runs (created on the first save).

    Parameters
    ----------
    folder : str or Path
        Where the run files go.
    """

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)

    def _path(self, key: str) -> Path:
        digest = hashlib.sha256(key.encode("utf-8")).hexdigest()[:20]
        return self.folder / f"run-{digest}.nc"

    def load(self, fn: Callable[..., Any], kwargs: dict[str, Any]) -> xr.Dataset | None:
        """The stored result of this run, or None (not stored, unreadable, another run's)."""
        from bayes_featsel.io import load_checked

        key = run_key(fn, kwargs)
        path = self._path(key)
        if not path.is_file():
            return None
        try:
            groups = load_checked(path, {FORMAT: FORMAT_VERSION}).groups
        except (OSError, ValueError, TypeError, KeyError):
            return None  # a damaged file is computed again
        ds = groups.get("/")
        if set(groups) != {"/"} or ds is None or ds.attrs.get(KEY_ATTR) != key:
            return None
        ds.attrs = {k: v for k, v in ds.attrs.items() if k != KEY_ATTR}
        return ds

    def save(self, fn: Callable[..., Any], kwargs: dict[str, Any], result: Any) -> bool:
        """Keep a finished run's result (an ``xr.Dataset``; anything else is not kept)."""
        if not isinstance(result, xr.Dataset):
            return False
        from bayes_featsel.io import save_groups

        key = run_key(fn, kwargs)
        self.folder.mkdir(parents=True, exist_ok=True)
        stored = result.copy()
        stored.attrs = {**result.attrs, KEY_ATTR: key}
        save_groups(self._path(key), {"/": stored}, format_name=FORMAT,
                    format_version=FORMAT_VERSION)  # fmt: skip
        return True

    def count(self) -> int:
        """How many run files the folder holds."""
        return len(list(self.folder.glob("run-*.nc"))) if self.folder.is_dir() else 0

    def clear(self) -> None:
        """Remove the run files and the folder (once the experiment's own files are written)."""
        if not self.folder.is_dir():
            return
        for path in self.folder.glob("run-*.nc"):
            path.unlink(missing_ok=True)
        try:
            self.folder.rmdir()
        except OSError:  # something else lives there: leave it
            pass
