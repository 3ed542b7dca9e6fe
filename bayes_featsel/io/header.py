"""The 512-byte checksummed header of a checked file (layout: ``docs/file_format.md``)."""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass

from bayes_featsel._checks import check_int
from bayes_featsel.io.errors import InvalidFileError, PathLike

__all__ = ["HDF5_SIGNATURE", "HEADER_SIZE", "MAGIC", "Header", "split_header"]

#: Size of the header of a checked file (an HDF5 userblock: a power of two, >= 512).
HEADER_SIZE = 512
#: First bytes of a checked file.
MAGIC = b"\x89BAYES-FEATSEL\r\n\x1a\n"
#: First bytes of an HDF5 file without a userblock (a plain netCDF-4 file).
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"

_HEADER_RE = re.compile(
    rb"format: ([A-Za-z0-9_.]{1,100})\n"
    rb"format_version: (0|[1-9][0-9]{0,8})\n"
    rb"payload_bytes: (0|[1-9][0-9]{0,18})\n"
    rb"payload_sha256: ([0-9a-f]{64})\n"
)


@dataclass(frozen=True)
class Header:
    """The 512-byte header of a checked file (its layout: ``docs/file_format.md``)."""

    format: str
    format_version: int
    payload_bytes: int
    payload_sha256: str

    @classmethod
    def for_payload(cls, fmt: str, version: int, payload: bytes) -> Header:
        """The header of ``payload`` as a file of format ``fmt`` at ``version``."""
        if not isinstance(fmt, str) or not re.fullmatch(r"[A-Za-z0-9_.]{1,100}", fmt):
            raise ValueError(f"format must be a name of letters, digits, '_' and '.', got {fmt!r}")
        version = check_int(version, "format_version", 0, 999_999_999)
        return cls(fmt, version, len(payload), hashlib.sha256(payload).hexdigest())

    def to_bytes(self) -> bytes:
        """The header as its 512 bytes."""
        text = (
            f"format: {self.format}\nformat_version: {self.format_version}\n"
            f"payload_bytes: {self.payload_bytes}\npayload_sha256: {self.payload_sha256}\n"
        ).encode("ascii")
        block = MAGIC + text
        if len(block) > HEADER_SIZE:  # pragma: no cover - the fields are bounded
            raise ValueError("header fields too long")
        return block + b"\0" * (HEADER_SIZE - len(block))


def split_header(data: bytes, path: PathLike) -> tuple[Header | None, bytes]:
    """Verify the header of a file's bytes and return it with the payload.

    Parameters
    ----------
    data : bytes
        The whole file.
    path : str or os.PathLike
        The file, for the error messages.

    Returns
    -------
    (Header or None, bytes)
        The header and the verified HDF5 payload; ``(None, data)`` for an HDF5 file
        without a header (a plain netCDF-4 file, such as :func:`~bayes_featsel.io.save_dataset`
        writes).

    Raises
    ------
    InvalidFileError
        A header that is not exactly the one its values render, a payload of another
        length (truncated or extended) or another SHA-256, or bytes that are neither.
    """
    n = len(data)
    if data[: len(MAGIC)] == MAGIC:
        if n < HEADER_SIZE:
            raise InvalidFileError(
                path, f"truncated: {n} bytes, less than its {HEADER_SIZE}-byte header"
            )
        block = bytes(data[:HEADER_SIZE])
        m = _HEADER_RE.match(block, len(MAGIC))
        header = None
        if m:
            header = Header(m[1].decode(), int(m[2]), int(m[3]), m[4].decode())
        if header is None or header.to_bytes() != block:
            raise InvalidFileError(path, "corrupt header (bytes 0-511 are not a valid header)")
        payload = bytes(data[HEADER_SIZE:])
        if len(payload) != header.payload_bytes:
            what = "truncated" if len(payload) < header.payload_bytes else "extended"
            raise InvalidFileError(
                path,
                f"{what}: its header announces {header.payload_bytes} payload bytes, the file "
                f"holds {len(payload)}",
            )
        if hashlib.sha256(payload).hexdigest() != header.payload_sha256:
            raise InvalidFileError(
                path, "checksum mismatch: the payload's SHA-256 differs from its header's "
                "(the file is corrupt or was edited)"
            )  # fmt: skip
        return header, payload
    if data[: len(HDF5_SIGNATURE)] == HDF5_SIGNATURE:
        return None, bytes(data)
    if n < len(MAGIC) and MAGIC.startswith(bytes(data)):
        raise InvalidFileError(path, f"truncated: {n} bytes, inside its header")
    raise InvalidFileError(
        path, "not a bayes_featsel file: it starts with neither the bayes_featsel header nor "
        "the HDF5 signature"
    )  # fmt: skip
