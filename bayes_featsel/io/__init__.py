"""netCDF files of counts, selector state and run checkpoints (a leaf: xarray + h5netcdf).

One module per job:

- :mod:`~bayes_featsel.io.errors`: :class:`InvalidFileError`, :class:`LockedError` and the
  check of a file name;
- :mod:`~bayes_featsel.io.json`: bounded JSON, netCDF-friendly attributes, parameters and
  the state of a numpy ``Generator``;
- :mod:`~bayes_featsel.io.header`: the 512-byte checksummed header of a checked file;
- :mod:`~bayes_featsel.io.atomic`: atomic writes (a temporary file, flushed, renamed);
- :mod:`~bayes_featsel.io.locking`: the advisory lock of a file, one writer at a time;
- :mod:`~bayes_featsel.io.netcdf`: Datasets and groups, encoded in memory and written
  atomically; the hardened reader (header verified, HDF5 structure inspected, then parsed);
- :mod:`~bayes_featsel.io.schema`: the allow-lists a reader checks groups, variables and
  attributes against.

The layout of a checked file (selector files and run checkpoints) and what reading one
checks are specified in ``docs/file_format.md``.
"""

from bayes_featsel.io.atomic import remove_orphans, write_atomic, write_bytes
from bayes_featsel.io.errors import InvalidFileError, LockedError, PathLike, check_path
from bayes_featsel.io.header import HDF5_SIGNATURE, HEADER_SIZE, MAGIC, Header, split_header
from bayes_featsel.io.json import (
    BIT_GENERATORS,
    JSON_ATTRS,
    MAX_JSON_CHARS,
    MAX_JSON_DEPTH,
    decode_attrs,
    encode_attrs,
    generator_from_state,
    generator_state,
    params_from_json,
    params_to_json,
    parse_json,
    to_json,
)
from bayes_featsel.io.locking import lock, lock_path
from bayes_featsel.io.netcdf import (
    ENGINE,
    CheckedFile,
    encode_groups,
    invalid_file,
    load_checked,
    load_dataset,
    load_groups,
    read_bytes,
    save_dataset,
    save_groups,
)
from bayes_featsel.io.schema import (
    Var,
    attr_int,
    attr_json,
    attr_str,
    check_attrs,
    check_format,
    check_variables,
    check_version,
    scalar,
)

__all__ = [
    "BIT_GENERATORS",
    "ENGINE",
    "HDF5_SIGNATURE",
    "HEADER_SIZE",
    "JSON_ATTRS",
    "MAGIC",
    "MAX_JSON_CHARS",
    "MAX_JSON_DEPTH",
    "CheckedFile",
    "Header",
    "InvalidFileError",
    "LockedError",
    "PathLike",
    "Var",
    "attr_int",
    "attr_json",
    "attr_str",
    "check_attrs",
    "check_format",
    "check_path",
    "check_variables",
    "check_version",
    "decode_attrs",
    "encode_attrs",
    "encode_groups",
    "generator_from_state",
    "generator_state",
    "invalid_file",
    "load_checked",
    "load_dataset",
    "load_groups",
    "lock",
    "lock_path",
    "params_from_json",
    "params_to_json",
    "parse_json",
    "read_bytes",
    "remove_orphans",
    "save_dataset",
    "save_groups",
    "scalar",
    "split_header",
    "to_json",
    "write_atomic",
    "write_bytes",
]
