"""Declarative op specifications: what each request carries, what its reply holds, which errors.

Servers validate arguments with :func:`validate_args`; ``protocol/README.md``'s op tables are
generated from the same specs (``tools/docgen.py``), so documentation and checks agree.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from protocol.errors import ErrorCode, ProtocolError


class _NoDefault:
    def __repr__(self) -> str:
        return "NO_DEFAULT"


#: Marks a field without a default value.
NO_DEFAULT: Any = _NoDefault()

#: Field kinds and what they accept on the wire.
KINDS: dict[str, str] = {
    "int": "signed 64-bit integer (bool is not an int)",
    "uint": "unsigned 64-bit integer",
    "float": "finite 64-bit float (an int is accepted and converted)",
    "bool": "true or false",
    "str": "UTF-8 text",
    "bytes": "msgpack bin",
    "list": "array",
    "map": "map with str keys",
    "enum": "one of the listed strings",
}

INT64_MIN: int = -(2**63)
INT64_MAX: int = 2**63 - 1
UINT64_MAX: int = 2**64 - 1


@dataclass(frozen=True)
class Field:
    """One named field of a request or reply.

    ``required=False`` without a default: the field may be absent (or nil) and is then left out
    of the validated arguments.  A default implies ``required=False`` and is filled in.
    ``min``/``max`` bound numbers; ``max_len`` bounds str (characters), bytes and lists;
    ``choices`` lists enum values (for a list, the allowed values of its items); ``item`` is the
    kind of a list's items; ``shape`` declares the fields of a map (or of each map of a list).
    """

    name: str
    kind: str
    required: bool = True
    default: Any = NO_DEFAULT
    unit: str = ""
    doc: str = ""
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] | None = None
    max_len: int | None = None
    item: str | None = None
    shape: MapSpec | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown field kind {self.kind!r}")
        if self.item is not None and self.item not in KINDS:
            raise ValueError(f"unknown item kind {self.item!r}")
        if self.default is not NO_DEFAULT and self.required:
            object.__setattr__(self, "required", False)
        if self.kind == "enum" and not self.choices:
            raise ValueError(f"enum field {self.name!r} needs choices")
        if self.shape is not None and "map" not in (self.kind, self.item):
            raise ValueError(f"field {self.name!r} has a shape but holds no map")

    @property
    def has_default(self) -> bool:
        return self.default is not NO_DEFAULT


@dataclass(frozen=True)
class MapSpec:
    """A map that travels inside a field (the items of a list, say): its name, meaning, fields.

    ``open``: keys beyond ``fields`` are let through unchecked (for maps a newer peer may extend).
    """

    name: str
    doc: str
    fields: tuple[Field, ...]
    open: bool = False


@dataclass(frozen=True)
class OpSpec:
    """One request type: its name, what it does, its argument and result fields, its errors."""

    name: str
    doc: str
    args: tuple[Field, ...] = ()
    result: tuple[Field, ...] = ()
    errors: tuple[ErrorCode, ...] = ()
    #: True when the result map may hold keys beyond ``result`` (e.g. backend-specific ones).
    open_result: bool = False
    _by_name: dict[str, Field] = field(default_factory=dict, init=False, repr=False, compare=False)
    #: the arguments' check compiled once (:func:`compile_fields`), None where it cannot be
    _fast_args: Callable[[dict[str, Any]], dict[str, Any] | None] | None = field(
        default=None, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        self._by_name.update({f.name: f for f in self.args})
        object.__setattr__(self, "_fast_args", compile_fields(self.args))


def _type_name(value: Any) -> str:
    if value is None:
        return "nil"
    return {
        bool: "bool",
        int: "int",
        float: "float",
        str: "str",
        bytes: "bytes",
        list: "list",
        dict: "map",
    }.get(type(value), type(value).__name__)


def _bad(where: str, expected: str, value: Any) -> ProtocolError:
    shown = repr(value)
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return ProtocolError(
        ErrorCode.BadValue,
        f"{where}: expected {expected}, got {_type_name(value)} {shown}",
    )


def _too_long(where: str, length: int, limit: int) -> ProtocolError:
    return ProtocolError(ErrorCode.BadLength, f"{where}: length {length} exceeds the limit {limit}")


def _bound(x: float) -> str:
    """A field bound as people write it: 75, not 75.0; 0.5 as is."""
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


def check_value(f: Field, value: Any, where: str | None = None) -> Any:
    """Check one value against a field; return it (ints converted for float); BadValue if not."""
    where = where or f.name
    kind = f.kind
    if kind in ("int", "uint"):
        if type(value) is not int:
            raise _bad(where, kind, value)
        lo, hi = (INT64_MIN, INT64_MAX) if kind == "int" else (0, UINT64_MAX)
        if not lo <= value <= hi:
            raise _bad(where, f"{kind} within {lo} .. {hi}", value)
    elif kind == "float":
        if type(value) is int:
            if not INT64_MIN <= value <= UINT64_MAX:
                raise _bad(where, "float", value)
            value = float(value)
        elif type(value) is not float:
            raise _bad(where, "float", value)
        if not math.isfinite(value):
            raise _bad(where, "finite float", value)
    elif kind == "bool":
        if type(value) is not bool:
            raise _bad(where, "bool", value)
    elif kind in ("str", "enum"):
        if type(value) is not str:
            raise _bad(where, "str", value)
        if kind == "enum" and value not in (f.choices or ()):
            raise _bad(where, "one of " + ", ".join(f.choices or ()), value)
    elif kind == "bytes":
        if type(value) is not bytes:
            raise _bad(where, "bytes", value)
    elif kind == "list":
        if type(value) is not list:
            raise _bad(where, "list", value)
        if f.max_len is not None and len(value) > f.max_len:  # before looking at any item
            raise _too_long(where, len(value), f.max_len)
        if f.item is not None:
            item_field = Field(f.name, f.item, choices=f.choices, shape=f.shape)
            value = [check_value(item_field, v, f"{where}[{i}]") for i, v in enumerate(value)]
    elif kind == "map":
        if type(value) is not dict:
            raise _bad(where, "map", value)
        if f.shape is not None:
            value = validate_fields(f.shape.fields, value, where=where, allow_extra=f.shape.open)
    if f.max_len is not None and kind in ("str", "bytes") and len(value) > f.max_len:
        raise _too_long(where, len(value), f.max_len)
    if kind in ("int", "uint", "float"):
        low = f.min is not None and value < f.min
        high = f.max is not None and value > f.max
        if (low or high) and f.min is not None and f.max is not None:  # name the whole range
            unit = f" {f.unit}" if f.unit else ""
            raise _bad(where, f"{kind} within {_bound(f.min)} .. {_bound(f.max)}{unit}", value)
        if low:
            raise _bad(where, f"{kind} >= {f.min}", value)
        if high:
            raise _bad(where, f"{kind} <= {f.max}", value)
    return value


def validate_fields(
    fields: Sequence[Field],
    values: Mapping[str, Any],
    *,
    where: str,
    allow_extra: bool = False,
) -> dict[str, Any]:
    """Validate a map against fields: unknown keys → BadRequest, missing → BadRequest, types →
    BadValue.  Returns a new dict with defaults filled and optional absent fields left out."""
    if type(values) is not dict:
        raise _bad(where, "map", values)
    known = {f.name for f in fields}
    if not allow_extra:
        extra = [k for k in values if k not in known]
        if extra:
            raise ProtocolError(
                ErrorCode.BadRequest,
                f"{where}: unknown field(s) {', '.join(sorted(map(str, extra)))[:200]}",
            )
    out: dict[str, Any] = {k: v for k, v in values.items() if k not in known} if allow_extra else {}
    for f in fields:
        value = values.get(f.name)
        if f.name not in values or (value is None and not f.required):
            if f.has_default:
                out[f.name] = f.default
            elif f.required:
                raise ProtocolError(ErrorCode.BadRequest, f"{where}: missing field {f.name!r}")
            continue
        out[f.name] = check_value(f, value, f"{where}.{f.name}")
    return out


#: What a compiled check returns for a value it does not pass.
_BAD: Any = object()


def _leaf_check(f: Field) -> Callable[[Any], Any] | None:
    """One scalar field's check as a closure (the value, converted as :func:`check_value`
    converts it, or ``_BAD``); None for a kind that is not a plain scalar."""
    kind, low, high = f.kind, f.min, f.max
    if kind == "float":

        def check_float(v: Any) -> Any:
            if type(v) is int and INT64_MIN <= v <= UINT64_MAX:
                v = float(v)
            elif type(v) is not float or not math.isfinite(v):
                return _BAD
            if (low is not None and v < low) or (high is not None and v > high):
                return _BAD
            return v

        return check_float
    if kind in ("int", "uint"):
        lo: float
        hi: float
        lo, hi = (0, UINT64_MAX) if kind == "uint" else (INT64_MIN, INT64_MAX)
        lo = lo if low is None else max(lo, low)
        hi = hi if high is None else min(hi, high)

        def check_int(v: Any) -> Any:
            return v if type(v) is int and lo <= v <= hi else _BAD

        return check_int
    if kind == "bool":
        return lambda v: v if type(v) is bool else _BAD
    if kind in ("str", "enum", "bytes"):
        want = bytes if kind == "bytes" else str
        choices = frozenset(f.choices or ()) if kind == "enum" else None
        limit = f.max_len if kind != "enum" else None

        def check_text(v: Any) -> Any:
            if type(v) is not want or (limit is not None and len(v) > limit):
                return _BAD
            return v if choices is None or v in choices else _BAD

        return check_text
    return None


def compile_fields(
    fields: Sequence[Field],
) -> Callable[[dict[str, Any]], dict[str, Any] | None] | None:
    """:func:`validate_fields` for fields of plain scalar kinds, compiled once: a function
    returning what it returns for a map that passes, None for one that does not (then the full
    check runs, for its message).  None where a field is a list or map (those take the full
    check every time)."""
    checks = []
    for f in fields:
        check = _leaf_check(f)
        if check is None:
            return None
        checks.append((f.name, f.required, f.default, check))
    known = frozenset(f.name for f in fields)

    def validate(values: dict[str, Any]) -> dict[str, Any] | None:
        if not known.issuperset(values):
            return None
        out: dict[str, Any] = {}
        for name, required, default, check in checks:
            value = values.get(name)
            if value is None:
                if required:
                    return None
                if default is not NO_DEFAULT:
                    out[name] = default
                continue
            value = check(value)
            if value is _BAD:
                return None
            out[name] = value
        return out

    return validate


def validate_args(
    spec: OpSpec,
    args: Mapping[str, Any],
    request_id: int | None = None,
) -> dict[str, Any]:
    """Validate a request's arguments; ``ProtocolError`` (non-fatal, with ``request_id``) if bad."""
    fast = spec._fast_args
    if fast is not None and type(args) is dict:
        out = fast(args)
        if out is not None:
            return out
    try:
        return validate_fields(spec.args, args, where=spec.name)
    except ProtocolError as exc:
        exc.request_id = request_id
        raise


def validate_result(spec: OpSpec, result: Mapping[str, Any]) -> dict[str, Any]:
    """Validate a reply's result map against ``spec.result`` (used by clients and tests)."""
    return validate_fields(
        spec.result, result, where=f"{spec.name} result", allow_extra=spec.open_result
    )


def lookup_op(registry: Mapping[str, OpSpec], op: str, request_id: int | None = None) -> OpSpec:
    """The spec for ``op``; ``ProtocolError(BadOp)`` (non-fatal) when the protocol has none."""
    spec = registry.get(op)
    if spec is None:
        raise ProtocolError(ErrorCode.BadOp, f"unknown op {op[:64]!r}", request_id=request_id)
    return spec


@dataclass(frozen=True)
class EventSpec:
    """One server-pushed event: its name, what it means, its body fields."""

    name: str
    doc: str
    body: tuple[Field, ...] = ()
