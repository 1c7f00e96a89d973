"""The attachment rmw_zenoh puts on every published sample (design document, "Publishers").

Layout, little-endian: sequence number (int64), source timestamp in ns since the UNIX epoch (int64), the
GID length as one byte (always 16) and the 16 GID bytes. It is what zenoh's own serializer writes for
``(int64, int64, 16 x uint8)``: the length is a LEB128 varint, one byte for 16.
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass

GID_SIZE = 16
_HEAD = struct.Struct("<qqB")
SIZE = _HEAD.size + GID_SIZE            # 33 bytes


class AttachmentError(ValueError):
    """An attachment that does not have rmw_zenoh's layout."""


@dataclass(frozen=True)
class Attachment:
    sequence_number: int
    source_timestamp_ns: int
    gid: bytes

    def encode(self) -> bytes:
        if len(self.gid) != GID_SIZE:
            raise AttachmentError(f"GID must be {GID_SIZE} bytes, got {len(self.gid)}")
        return _HEAD.pack(self.sequence_number, self.source_timestamp_ns, GID_SIZE) + self.gid

    @staticmethod
    def decode(raw: bytes) -> Attachment:
        if len(raw) != SIZE:
            raise AttachmentError(f"attachment of {len(raw)} bytes (expected {SIZE})")
        seq, stamp, n = _HEAD.unpack_from(raw)
        if n != GID_SIZE:
            raise AttachmentError(f"GID length byte {n} (expected {GID_SIZE})")
        return Attachment(seq, stamp, bytes(raw[_HEAD.size:]))


def gid_for(token: str) -> bytes:
    """A 16-byte GID derived from an entity's liveliness token (unique per entity, like rmw_zenoh's,
    which hashes the token too; the hash function need not match, only uniqueness matters)."""
    return hashlib.blake2b(token.encode(), digest_size=GID_SIZE).digest()
