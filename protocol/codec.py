"""msgpack encoding of the wire messages, and the one decoder for untrusted bytes.

``decode`` checks the size first, then unpacks with tight msgpack limits (no ext types), then
validates strictly with pydantic. Whatever the bytes, it returns a valid model or raises
DecodeError.
"""

from __future__ import annotations

from enum import StrEnum
from typing import NoReturn, TypeVar

import msgpack
from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from icac.protocol.arrays import BAD_ARRAY
from icac.protocol.messages import LENGTH_MISMATCH, SCHEMA_VERSION_ERROR

# Element counts of one msgpack array or map: far above what any message needs, low enough that a
# hostile payload cannot make the unpacker build huge lists of tiny objects. A str or bin is one
# object, bounded by the payload limit alone.
MAX_ARRAY_LEN = 4096
MAX_MAP_LEN = 1024

M = TypeVar("M", bound=BaseModel)


class RejectReason(StrEnum):
    """Why a payload was rejected; the value is what the learner counts and logs."""

    OVERSIZE = "oversize"
    NOT_MSGPACK = "not_msgpack"
    NOT_A_MAP = "not_a_map"
    SCHEMA_VERSION = "schema_version"
    INVALID = "invalid"
    BAD_ARRAY = "bad_array"
    WRONG_SHAPE = "wrong_shape"
    WRONG_DTYPE = "wrong_dtype"
    NON_FINITE = "non_finite"
    UNKNOWN_WORKER_KIND = "unknown_worker_kind"
    BAD_KEY = "bad_key"
    OUT_OF_RANGE = "out_of_range"
    FINGERPRINT = "fingerprint"


class DecodeError(Exception):
    """A payload that is not a valid message; ``reason`` says which rule it broke."""

    def __init__(self, reason: RejectReason, message: str) -> None:
        super().__init__(f"{reason.value}: {message}")
        self.reason = reason
        self.message = message


def encode(msg: BaseModel, *, max_bytes: int | None = None) -> bytes:
    """msgpack of the model as a plain map (an Array is a map of dtype, shape and data); a field
    that is None is left out (the wire has no nil).

    Raises ValueError if the payload exceeds ``max_bytes`` (default: the model's ``max_bytes``),
    since every receiver would reject it.
    """
    payload = msgpack.packb(msg.model_dump(exclude_none=True), use_bin_type=True)
    limit = max_bytes if max_bytes is not None else getattr(msg, "max_bytes", None)
    if limit is not None and len(payload) > limit:
        raise ValueError(
            f"encoded {type(msg).__name__} is {len(payload)} bytes, over the limit of {limit}"
        )
    return payload


def decode(
    payload: bytes | bytearray | memoryview, cls: type[M], *, max_bytes: int | None = None
) -> M:
    """Validate ``payload`` as a ``cls``; raise DecodeError (only) if it is not one."""
    limit = max_bytes if max_bytes is not None else getattr(cls, "max_bytes", None)
    if limit is None:
        raise TypeError(f"{cls.__name__} has no max_bytes: pass max_bytes to decode it")
    size = memoryview(payload).nbytes
    if size > limit:
        raise DecodeError(
            RejectReason.OVERSIZE, f"{cls.__name__} payload of {size} bytes exceeds {limit}"
        )
    try:
        obj = msgpack.unpackb(
            payload,
            raw=False,
            use_list=True,
            strict_map_key=True,
            max_str_len=limit,
            max_bin_len=limit,
            max_array_len=MAX_ARRAY_LEN,
            max_map_len=MAX_MAP_LEN,
            max_ext_len=0,
            ext_hook=_no_ext,
        )
    except Exception as err:  # the C unpacker raises several types (ValueError, StackError, ...)
        raise DecodeError(
            RejectReason.NOT_MSGPACK, f"{cls.__name__}: {type(err).__name__}: {err}"
        ) from None
    if not isinstance(obj, dict):
        raise DecodeError(
            RejectReason.NOT_A_MAP, f"{cls.__name__} payload is a {type(obj).__name__}, not a map"
        )
    if "schema_version" in cls.model_fields and "schema_version" not in obj:
        # The field has a default for Python callers; on the wire it is required.
        raise DecodeError(RejectReason.SCHEMA_VERSION, f"{cls.__name__} has no schema_version")
    try:
        return cls.model_validate(obj, strict=True)
    except ValidationError as err:
        _reject(err, cls)


def _no_ext(code: int, data: bytes) -> NoReturn:
    raise ValueError(f"msgpack ext type {code} is not allowed")


_RANGE_ERRORS = frozenset({"greater_than", "greater_than_equal", "less_than", "less_than_equal"})


def _reason(error: ErrorDetails) -> RejectReason:
    """Map one pydantic error to a reject reason (error types first, then field names)."""
    kind, loc = error["type"], error["loc"]
    field = loc[-1] if loc else None
    if kind == SCHEMA_VERSION_ERROR:
        return RejectReason.SCHEMA_VERSION
    if kind == BAD_ARRAY:
        return RejectReason.BAD_ARRAY
    if kind == LENGTH_MISMATCH:
        return RejectReason.WRONG_SHAPE
    if field == "worker_kind":
        return RejectReason.UNKNOWN_WORKER_KIND
    if field in ("worker_id", "run"):
        return RejectReason.BAD_KEY
    if kind == "finite_number":
        return RejectReason.NON_FINITE
    if kind in _RANGE_ERRORS:
        return RejectReason.OUT_OF_RANGE
    return RejectReason.INVALID


def _reject(err: ValidationError, cls: type) -> NoReturn:
    """Raise the DecodeError for a failed validation: SCHEMA_VERSION wins, else the first error."""
    errors = err.errors(include_url=False, include_input=False)
    reasons = [_reason(e) for e in errors]
    reason = RejectReason.SCHEMA_VERSION if RejectReason.SCHEMA_VERSION in reasons else reasons[0]
    first = errors[reasons.index(reason)]
    where = ".".join(str(p) for p in first["loc"]) or "message"
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    raise DecodeError(reason, f"{cls.__name__}.{where}: {first['msg']}{more}") from None
