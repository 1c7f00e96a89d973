"""ROS 2 message types through ``rosbags``: CDR (de)serialisation and RIHS01 type hashes (REP-2011).

``rosbags`` ships the standard message definitions of each distribution; Jazzy's are used (the first LTS
distribution with rmw_zenoh). Messages are ``rosbags`` dataclasses; :func:`make` builds one from nested
dicts so the rest of the link never imports ``rosbags`` itself.
"""

from __future__ import annotations

import functools
from typing import Any

from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.base import Nodetype

STORE = get_typestore(Stores.ROS2_JAZZY)


class CdrError(ValueError):
    """A payload that does not deserialise as the expected type."""


@functools.cache
def type_hash(ros_type: str) -> str:
    """``RIHS01_<sha256 hex>`` of the type description (REP-2011), as rosidl generates it."""
    return STORE.hash_rihs01(ros_type)


def known(ros_type: str) -> bool:
    return ros_type in STORE.types


def make(ros_type: str, **fields: Any) -> Any:
    """A message of ``ros_type``; nested messages may be given as dicts (missing fields: zero / empty)."""
    cls = STORE.types[ros_type]
    kwargs = {}
    for name, ftype in _field_types(ros_type).items():
        value = fields.pop(name, None)
        kwargs[name] = _value(ftype, value)
    if fields:
        raise TypeError(f"{ros_type}: unknown field(s) {', '.join(sorted(fields))}")
    return cls(**kwargs)


@functools.cache
def _field_types(ros_type: str) -> dict[str, Any]:
    return {name: desc for name, desc in STORE.fielddefs[ros_type][1]}


_DTYPES = {"float64": "float64", "float32": "float32", "uint8": "uint8", "int8": "int8", "uint16": "uint16",
           "int16": "int16", "uint32": "uint32", "int32": "int32", "uint64": "uint64", "int64": "int64",
           "bool": "bool", "byte": "uint8", "char": "uint8", "octet": "uint8"}


def _value(desc: Any, value: Any) -> Any:
    """``value`` (or the field's zero) in the form rosbags expects for a field descriptor."""
    import numpy as np

    kind, detail = desc
    if kind == Nodetype.BASE:                        # detail: (type name, string bound)
        if value is not None:
            return value
        return "" if detail[0] == "string" else (False if detail[0] == "bool" else 0)
    if kind == Nodetype.NAME:                        # a nested message (detail: its type)
        return value if value is not None and not isinstance(value, dict) else make(detail, **(value or {}))
    elem, length = detail                            # ARRAY (fixed length) or SEQUENCE
    if elem[0] == Nodetype.BASE and elem[1][0] != "string":   # numbers travel as numpy arrays
        dtype = np.dtype(_DTYPES[elem[1][0]])
        if value is None:
            value = np.zeros(length if kind == Nodetype.ARRAY else 0, dtype=dtype)
        return np.asarray(value, dtype=dtype)
    if value is None:
        return [] if kind == Nodetype.SEQUENCE else [_value(elem, None) for _ in range(length)]
    if elem[0] == Nodetype.NAME:
        return [v if not isinstance(v, dict) else make(elem[1], **v) for v in value]
    return list(value)


def encode(ros_type: str, msg: Any) -> bytes:
    """CDR little-endian with the 4-byte encapsulation header, as rmw_zenoh puts it on the wire."""
    return bytes(STORE.serialize_cdr(msg, ros_type))


def decode(ros_type: str, raw: bytes) -> Any:
    try:
        return STORE.deserialize_cdr(raw, ros_type)
    except Exception as exc:  # noqa: BLE001 - rosbags raises several kinds on truncated / garbage input
        raise CdrError(f"payload of {len(raw)} bytes is not a valid CDR {ros_type} ({type(exc).__name__}: {exc})") from None
