"""Deterministic filling of any ROS message with varied values, for round-trip tests.

Every field (nested messages, sequences, fixed arrays, strings) gets a value derived from a seed, with
floats rounded to their wire precision so that equality after a DDS round trip is exact.
"""

from __future__ import annotations

import importlib
import re

import numpy as np

_INT_RANGES = {
    "int8": (-128, 127), "uint8": (0, 255), "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1), "int64": (-2**40, 2**40),
    "uint64": (0, 2**40), "octet": (0, 255), "char": (0, 255), "byte": (0, 255),
}


def _message_class(type_name: str):
    package, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def _value(type_name: str, rng: np.random.Generator):
    if type_name in ("double", "float64"):
        return float(rng.normal() * 10)
    if type_name in ("float", "float32"):  # rosidl names float32 "float"
        return float(np.float32(rng.normal() * 10))
    if type_name == "boolean":
        return bool(rng.integers(2))
    if type_name in _INT_RANGES:
        lo, hi = _INT_RANGES[type_name]
        return int(rng.integers(lo, hi, endpoint=True))
    if type_name.startswith("string") or type_name.startswith("wstring"):
        return "v" + "".join(rng.choice(list("abcxyz:/_0123456789"), size=int(rng.integers(0, 12))))
    return fill(_message_class(type_name)(), rng)


def fill(msg, rng: np.random.Generator | int):
    """Fill every field of msg in place (and return it)."""
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    for field, type_name in msg.get_fields_and_field_types().items():
        seq = re.fullmatch(r"sequence<(.+?)(, \d+)?>", type_name)
        arr = re.fullmatch(r"(.+)\[(\d+)\]", type_name)
        if seq:
            inner, n = seq.group(1), int(rng.integers(0, 5))
            if inner in ("uint8", "octet"):  # byte blobs (image data): longer, as bytes
                value = np.frombuffer(rng.bytes(int(rng.integers(0, 64))), np.uint8).tolist()
            else:
                value = [_value(inner, rng) for _ in range(n)]
        elif arr:
            value = [_value(arr.group(1), rng) for _ in range(int(arr.group(2)))]
        else:
            value = _value(type_name, rng)
        if isinstance(value, list) and value and isinstance(value[0], (int, float)) and seq:
            current = getattr(msg, field)
            if not isinstance(current, list):  # array.array-backed numeric sequence
                value = type(current)(current.typecode, value)
        elif isinstance(value, list) and arr and value and isinstance(value[0], (int, float)):
            value = np.array(value, dtype=getattr(msg, field).dtype)
        setattr(msg, field, value)
    return msg
