"""How values become SQLite cells: JSON text (numpy scalars and arrays as lists) and ``.npy``
bytes without pickling."""

from __future__ import annotations

import io
import json
import math
from typing import Any

import numpy as np

from ..errors import StoreError


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"object of type {type(obj).__name__} is not JSON serializable")


def _dumps(value: Any, what: str) -> str:
    try:
        return json.dumps(value, default=_json_default, separators=(",", ":"))
    except (TypeError, ValueError) as exc:
        raise StoreError(f"{what} is not JSON-serialisable: {exc}") from exc


def _loads(text: str, what: str) -> Any:
    try:
        return json.loads(text)
    except (TypeError, ValueError) as exc:
        raise StoreError(f"stored {what} is not valid JSON: {exc}") from exc


def _npy(array: Any, what: str) -> bytes:
    buf = io.BytesIO()
    try:
        np.save(buf, np.asarray(array), allow_pickle=False)
    except (TypeError, ValueError) as exc:
        raise StoreError(f"{what} cannot be stored as .npy without pickling: {exc}") from exc
    return buf.getvalue()


def _npy_view(data: bytes) -> np.ndarray:
    """The array of ``.npy`` bytes as a read-only view of them (no copy; ``np.load`` copies).

    Raises:
        ValueError: not a ``.npy`` array of a plain dtype (objects would need pickling), or
            the bytes do not hold the array its header names.
    """
    buf = io.BytesIO(data)
    version = np.lib.format.read_magic(buf)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(buf)
    elif version == (2, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(buf)
    else:  # 3.0 (utf-8 field names): rare; decoded by numpy, a copy
        loaded: np.ndarray = np.load(io.BytesIO(data), allow_pickle=False)
        loaded.setflags(write=False)
        return loaded
    if dtype.hasobject:
        raise ValueError("the array holds Python objects")
    count = math.prod(shape)
    offset = buf.tell()
    if len(data) - offset != count * dtype.itemsize:
        raise ValueError(f"{len(data) - offset} data bytes for {count} items of {dtype.itemsize} bytes")
    flat = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
    return flat.reshape(shape, order="F" if fortran else "C")


def _float(value: float | None) -> float:
    return math.nan if value is None else float(value)
