"""netCDF files of counts, selector state and run checkpoints (a leaf: xarray + h5netcdf).

One module per job:

- :mod:`~bayes_featsel.io.errors`: :class:`InvalidFileError`, :class:`LockedError` and the
  check of a file name;
- :mod:`~bayes_featsel.io.json`: bounded JSON, netCDF-friendly attributes, parameters and
  the state of a numpy ``Generator``;
- :mod:`~bayes_featsel.io.header`: the 512-byte checksummed header of a checked file;
- :mod:`~bayes_featsel.io.atomic`: atomic writes (a temporary file, flushed, renamed);
- :mod:`~bayes_featsel.io.locking`: the advisory lock of a file, one writer at a time;
- :mod:`~bayes_featsel.io.netcdf`: Datasets and groups, encoded in memory (no dask lock)
  and written atomically; the hardened reader (a regular file only, header verified, HDF5
  structure inspected, then parsed);
- :mod:`~bayes_featsel.io.schema`: the allow-lists a reader checks groups, variables and
  attributes against.

``__all__`` is the public API; the building blocks of the file readers of
:mod:`bayes_featsel.online`, :mod:`bayes_featsel.pooled` and :mod:`bayes_featsel.counts`
(the header, allow-lists, bounded JSON) are used through their modules
(``io.schema.Var``, ``io.header.split_header``, ...), as are those of the kept runs and
figure files of :mod:`bayes_featsel.experiments`.  The layout of a checked file (selector
files, run checkpoints, pooled priors, sparse counts, kept runs, calibration evaluations,
figure files) and what reading one checks are specified in ``docs/file_format.md``.
"""

from bayes_featsel.io import atomic as atomic
from bayes_featsel.io import errors as errors
from bayes_featsel.io import header as header
from bayes_featsel.io import json as json
from bayes_featsel.io import locking as locking
from bayes_featsel.io import netcdf as netcdf
from bayes_featsel.io import schema as schema
from bayes_featsel.io.atomic import write_atomic, write_bytes
from bayes_featsel.io.errors import InvalidFileError, LockedError, check_path
from bayes_featsel.io.errors import PathLike as PathLike
from bayes_featsel.io.json import (
    decode_attrs,
    encode_attrs,
    generator_from_state,
    generator_state,
    params_from_json,
    params_to_json,
)
from bayes_featsel.io.locking import lock
from bayes_featsel.io.netcdf import (
    ENGINE,
    load_checked,
    load_dataset,
    load_groups,
    save_dataset,
    save_groups,
)

__all__ = [
    "ENGINE",
    "InvalidFileError",
    "LockedError",
    "check_path",
    "decode_attrs",
    "encode_attrs",
    "generator_from_state",
    "generator_state",
    "load_checked",
    "load_dataset",
    "load_groups",
    "lock",
    "params_from_json",
    "params_to_json",
    "save_dataset",
    "save_groups",
    "write_atomic",
    "write_bytes",
]
