"""The canonical bytes a MAC is computed over: one request, one byte string, on both sides.

The signer and the verifier each hold the request as plain data (a dict, a dataclass, or any
object with the fields as attributes: the node converts a ``rosidl`` message by field name) and
the interface's *schema*, the field names and types in their declared order, built from the same
``.msg``/``.srv`` definitions rosidl generates (``Struct.from_field_types`` reads the type strings
of ``get_fields_and_field_types()``). Because the encoding follows the schema, never the Python
type of a value, the bytes depend only on what goes over the wire: a ``float32`` field is rounded
to float32 before it is encoded (as DDS will round it), an int given for a double is that double.

Encoding (every integer big-endian; nothing is ambiguous, so two different requests never
share their bytes):

- ``boolean`` 1 byte (0 or 1); integers and ``octet``/``char`` their width, two's complement
  for signed types, range-checked; ``float``/``double`` IEEE-754 binary32/binary64 bytes, so
  NaN payloads and -0.0 are kept exactly;
- ``string``/``wstring`` a uint32 byte count, then the UTF-8 bytes;
- ``sequence<T>`` (bounded or not) a uint32 element count, then each element; ``T[N]`` its N
  elements (the count is the schema's);
- a nested message its fields in declared order (the schema says which, so no names or tags are
  needed inside a value).

:func:`signing_input` prefixes the request's bytes with a version tag, the robot's namespace,
the interface's ROS name, the schema's type name and a SHA-256 fingerprint of the schema (names
and types), then the authenticator's key id, counter and stamp: a MAC made for one robot,
interface, type or counter is worthless for another.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
import struct
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Final, TypeAlias

from hopper_core.errors import HopperError

#: Version tag at the start of every signing input; a new encoding gets a new tag.
MAGIC: Final = b"hopper-auth/1\n"


class CanonicalError(HopperError, ValueError):
    """A value does not fit its schema (missing field, wrong type, out of range, bad UTF-8)."""


# ----- the schema ---------------------------------------------------------------------------------

#: rosidl's primitive type names -> struct format (big-endian added at use).
_FORMATS: Final[dict[str, str]] = {
    "boolean": "?",
    "octet": "B",
    "byte": "B",
    "char": "B",
    "uint8": "B",
    "int8": "b",
    "uint16": "H",
    "int16": "h",
    "uint32": "I",
    "int32": "i",
    "uint64": "Q",
    "int64": "q",
    "float": "f",
    "float32": "f",
    "double": "d",
    "float64": "d",
}
_FLOATS: Final = frozenset({"f", "d"})
_BYTE_LIKE: Final = frozenset({"octet", "byte", "char", "uint8"})


@dataclass(frozen=True, slots=True)
class Primitive:
    """A number or a boolean (``type_name`` as rosidl spells it: ``uint8``, ``double`` ...)."""

    type_name: str

    def __post_init__(self) -> None:
        if self.type_name not in _FORMATS:
            raise CanonicalError(f"unsupported primitive type {self.type_name!r}")

    @property
    def text(self) -> str:
        return self.type_name


@dataclass(frozen=True, slots=True)
class Text:
    """``string`` or ``wstring``, with an optional bound (characters)."""

    wide: bool = False
    bound: int | None = None

    @property
    def text(self) -> str:
        base = "wstring" if self.wide else "string"
        return base if self.bound is None else f"{base}<{self.bound}>"


@dataclass(frozen=True, slots=True)
class Array:
    """``sequence<T>``, ``sequence<T, N>`` (at most ``bound``) or ``T[N]`` (exactly ``fixed``)."""

    element: FieldType
    bound: int | None = None
    fixed: int | None = None

    def __post_init__(self) -> None:
        if self.bound is not None and self.fixed is not None:
            raise CanonicalError("a sequence is bounded or fixed, not both")

    @property
    def text(self) -> str:
        if self.fixed is not None:
            return f"{self.element.text}[{self.fixed}]"
        if self.bound is not None:
            return f"sequence<{self.element.text}, {self.bound}>"
        return f"sequence<{self.element.text}>"


@dataclass(frozen=True, slots=True)
class Struct:
    """A message type: its name (``pkg/Type``) and its fields in declared order."""

    name: str
    fields: tuple[tuple[str, FieldType], ...]
    fingerprint: bytes = field(init=False, repr=False, compare=False)
    #: The compiled encoder (:func:`_compile`), made on the first :func:`encode`.
    compiled: Callable[[object, bytearray], None] | None = field(
        init=False, repr=False, compare=False, default=None
    )

    def __post_init__(self) -> None:
        names = [n for n, _ in self.fields]
        if len(set(names)) != len(names):
            raise CanonicalError(f"{self.name}: a field name appears twice")
        digest = hashlib.sha256(self.description.encode("utf-8")).digest()
        object.__setattr__(self, "fingerprint", digest)

    @property
    def text(self) -> str:
        return self.name

    @property
    def description(self) -> str:
        """The schema as one line: ``pkg/Type{name:type;...}``, nested types spelled out."""
        inner = ";".join(f"{n}:{_describe(t)}" for n, t in self.fields)
        return f"{self.name}{{{inner}}}"

    def without(self, *names: str) -> Struct:
        """The same type without the named fields (the authenticator is not signed over)."""
        missing = set(names) - {n for n, _ in self.fields}
        if missing:
            raise CanonicalError(f"{self.name} has no field {sorted(missing)[0]!r}")
        return Struct(self.name, tuple((n, t) for n, t in self.fields if n not in names))

    @classmethod
    def from_field_types(
        cls,
        name: str,
        field_types: Mapping[str, str],
        resolve: Callable[[str], Mapping[str, str]] | None = None,
    ) -> Struct:
        """The schema from rosidl's ``get_fields_and_field_types()`` (ordered) for type ``name``;
        ``resolve("pkg/Type")`` gives a nested type's field types (the node looks the class up)."""
        cache: dict[str, Struct] = {}

        def nested(type_name: str) -> Struct:
            if type_name not in cache:
                if resolve is None:
                    raise CanonicalError(f"{name}: no resolver for the nested type {type_name!r}")
                cache[type_name] = cls.from_field_types(type_name, resolve(type_name), resolve)
            return cache[type_name]

        return cls(name, tuple((n, parse_type(t, nested)) for n, t in field_types.items()))


FieldType: TypeAlias = Primitive | Text | Array | Struct


def _describe(t: FieldType) -> str:
    if isinstance(t, Struct):
        return t.description
    if isinstance(t, Array):
        inner = _describe(t.element)
        if t.fixed is not None:
            return f"{inner}[{t.fixed}]"
        if t.bound is not None:
            return f"sequence<{inner}, {t.bound}>"
        return f"sequence<{inner}>"
    return t.text


_SEQUENCE = re.compile(r"^sequence<(.+?)(?:,\s*(\d+))?>$")
_ARRAY = re.compile(r"^(.+)\[(\d+)\]$")
_STRING = re.compile(r"^(w?string)(?:<(\d+)>)?$")


def parse_type(type_string: str, nested: Callable[[str], Struct]) -> FieldType:
    """One rosidl type string (``double``, ``string<8>``, ``sequence<uint8, 4>``, ``uint8[32]``,
    ``pkg/Type``) as a field type; ``nested`` gives the schema of a message type."""
    t = type_string.strip()
    if m := _SEQUENCE.match(t):
        bound = int(m[2]) if m[2] is not None else None
        return Array(parse_type(m[1], nested), bound=bound)
    if m := _ARRAY.match(t):
        return Array(parse_type(m[1], nested), fixed=int(m[2]))
    if m := _STRING.match(t):
        return Text(wide=m[1] == "wstring", bound=int(m[2]) if m[2] is not None else None)
    if t in _FORMATS:
        return Primitive(t)
    if "/" in t:
        return nested(t)
    raise CanonicalError(f"unsupported field type {type_string!r}")


# ----- values ---------------------------------------------------------------------------------------

_U32 = struct.Struct(">I")


class _MisfitError(Exception):
    """Raised inside the encoder; :func:`encode` adds the field's path and raises CanonicalError
    (the path is built only on failure: the encoder sits on a 50 Hz path)."""

    def __init__(self, words: str) -> None:
        super().__init__(words)
        self.words = words
        self.path: list[str] = []


def _field(value: object, name: str) -> object:
    if isinstance(value, Mapping):
        if name not in value:
            raise _MisfitError(f"missing field {name!r}")
        return value[name]
    try:
        return getattr(value, name)
    except AttributeError:
        raise _MisfitError(f"missing field {name!r}") from None


def _items(value: object) -> list[object]:
    """A sequence value as a list: lists, tuples, bytes, ``array.array``, numpy arrays."""
    if type(value) is list:
        return value
    if isinstance(value, bytes | bytearray | memoryview):
        return list(bytes(value))
    if isinstance(value, str | Mapping) or not isinstance(value, Iterable):
        raise _MisfitError(f"expected a sequence, got {type(value).__name__}")
    tolist = getattr(value, "tolist", None)
    if callable(tolist):
        listed = tolist()
        if isinstance(listed, list):
            return listed
    return list(value)


_PACKERS: Final = {n: struct.Struct(">" + f) for n, f in _FORMATS.items()}


def _scalar(value: object) -> object:
    """A numpy scalar as the Python number it holds; anything else as it is."""
    item = getattr(value, "item", None)
    return item() if callable(item) else value


def _encode_primitive(t: Primitive, value: object, out: bytearray) -> None:
    name = t.type_name
    if type(value) not in (bool, int, float):
        if isinstance(value, bytes) and name in _BYTE_LIKE and len(value) == 1:
            value = value[0]  # rosidl's byte/octet: a one-byte bytes object
        elif isinstance(value, str) and name == "char" and len(value) == 1:
            value = ord(value)
        else:
            value = _scalar(value)
    fmt = _FORMATS[name]
    if fmt == "?":
        if not isinstance(value, bool):
            raise _MisfitError(f"expected a boolean, got {type(value).__name__}")
        out.append(1 if value else 0)
        return
    if fmt in _FLOATS:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise _MisfitError(f"expected a number, got {type(value).__name__}")
        try:
            out += _PACKERS[name].pack(float(value))
        except (OverflowError, struct.error):
            raise _MisfitError(f"{value!r} does not fit {name}") from None
        return
    if isinstance(value, bool) or not isinstance(value, int):
        raise _MisfitError(f"expected an integer, got {type(value).__name__}")
    try:
        out += _PACKERS[name].pack(value)
    except struct.error:
        raise _MisfitError(f"{value} outside {name}") from None


def _encode_text(t: Text, value: object, out: bytearray) -> None:
    if not isinstance(value, str):
        raise _MisfitError(f"expected a string, got {type(value).__name__}")
    if t.bound is not None and len(value) > t.bound:
        raise _MisfitError(f"{len(value)} characters, more than {t.bound}")
    try:
        raw = value.encode("utf-8")
    except UnicodeEncodeError as e:
        raise _MisfitError(f"not encodable as UTF-8 ({e.reason})") from None
    out += _U32.pack(len(raw))
    out += raw


def _encode(t: FieldType, value: object, out: bytearray) -> None:
    if isinstance(t, Primitive):
        _encode_primitive(t, value, out)
    elif isinstance(t, Text):
        _encode_text(t, value, out)
    elif isinstance(t, Array):
        items = _items(value)
        if t.fixed is not None:
            if len(items) != t.fixed:
                raise _MisfitError(f"{len(items)} elements, expected {t.fixed}")
        else:
            if t.bound is not None and len(items) > t.bound:
                raise _MisfitError(f"{len(items)} elements, more than {t.bound}")
            if len(items) > 0xFFFFFFFF:
                raise _MisfitError("too many elements")
            out += _U32.pack(len(items))
        element = t.element
        for i, v in enumerate(items):
            try:
                _encode(element, v, out)
            except _MisfitError as e:
                e.path.append(f"[{i}]")
                raise
    else:
        if value is None:
            raise _MisfitError("missing message")
        for name, ft in t.fields:
            try:
                _encode(ft, _field(value, name), out)
            except _MisfitError as e:
                e.path.append(f".{name}")
                raise


_Encoder: TypeAlias = Callable[[object, bytearray], None]


def _compile(t: FieldType) -> _Encoder:
    """An encoder of ``t`` specialised once: the common values (a Python bool, int, float,
    str; a message's attributes) packed without :func:`_encode`'s dispatch; anything else
    through :func:`_encode`'s own functions. It raises on any value it does not take as it is
    (:func:`encode` then runs :func:`_encode` from the start, which gives the bytes or the error:
    the two agree by construction, tests/core/test_auth_canonical.py checks it). The streams
    are signed and checked at 50 Hz: this is what makes them cheap."""
    if isinstance(t, Primitive):
        fmt, pack = _FORMATS[t.type_name], _PACKERS[t.type_name].pack
        if fmt == "?":

            def boolean(v: object, out: bytearray) -> None:
                if v is True:
                    out.append(1)
                elif v is False:
                    out.append(0)
                else:
                    _encode_primitive(t, v, out)

            return boolean
        exact: type = float if fmt in _FLOATS else int

        def number(v: object, out: bytearray) -> None:
            if type(v) is exact:
                out += pack(v)
            else:
                _encode_primitive(t, v, out)

        return number
    if isinstance(t, Text):
        if t.bound is not None:
            return lambda v, out: _encode_text(t, v, out)

        def text(v: object, out: bytearray) -> None:
            if type(v) is not str:
                _encode_text(t, v, out)
                return
            raw = v.encode("utf-8")
            out += _U32.pack(len(raw))
            out += raw

        return text
    if isinstance(t, Array):
        element, fixed, bound = _compile(t.element), t.fixed, t.bound

        def array(v: object, out: bytearray) -> None:
            items = _items(v)
            if fixed is not None:
                if len(items) != fixed:
                    raise _MisfitError("length")
            else:
                if (bound is not None and len(items) > bound) or len(items) > 0xFFFFFFFF:
                    raise _MisfitError("length")
                out += _U32.pack(len(items))
            for x in items:
                element(x, out)

        return array
    fields = tuple((name, _compile(ft)) for name, ft in t.fields)

    def message(v: object, out: bytearray) -> None:
        if v is None:
            raise _MisfitError("missing message")
        if isinstance(v, Mapping):
            for name, enc in fields:
                enc(v[name], out)
        else:
            for name, enc in fields:
                enc(getattr(v, name), out)

    return message


def encode(schema: Struct, value: object) -> bytes:
    """The canonical bytes of ``value`` (a mapping, a dataclass or an object with attributes)
    under ``schema``; CanonicalError, naming the field, if it does not fit."""
    if dataclasses.is_dataclass(value) and isinstance(value, type):
        raise CanonicalError("encode a dataclass instance, not the class")
    fast = schema.compiled
    if fast is None:
        fast = _compile(schema)
        object.__setattr__(schema, "compiled", fast)
    out = bytearray()
    try:
        fast(value, out)
        return bytes(out)
    except Exception:  # the general encoder below gives the bytes, or says what does not fit
        pass
    out = bytearray()
    try:
        _encode(schema, value, out)
    except _MisfitError as e:
        where = "".join(reversed(e.path)).lstrip(".")
        raise CanonicalError(f"{where}: {e.words}" if where else e.words) from None
    return bytes(out)


# ----- the signing input ----------------------------------------------------------------------------


def normalise_namespace(namespace: str) -> str:
    """A node's namespace as one spelling: ``/`` for none, else ``/a/b`` (no trailing slash)."""
    return "/" + namespace.strip("/")


def _lp(text: str, out: bytearray) -> None:
    raw = text.encode("utf-8")
    out += _U32.pack(len(raw))
    out += raw


@dataclass(frozen=True, slots=True, order=True)
class Stamp:
    """builtin_interfaces/Time: whole seconds since the Unix epoch (UTC) and nanoseconds."""

    sec: int
    nanosec: int

    def __post_init__(self) -> None:
        if not -(2**31) <= self.sec < 2**31:
            raise CanonicalError(f"stamp sec {self.sec} does not fit int32")
        if not 0 <= self.nanosec < 1_000_000_000:
            raise CanonicalError(f"stamp nanosec {self.nanosec} outside 0..999999999")

    @classmethod
    def from_seconds(cls, t: float) -> Stamp:
        """The stamp nearest ``t`` seconds since the epoch."""
        if not math.isfinite(t):
            raise CanonicalError(f"stamp {t!r} is not finite")
        sec, nanosec = divmod(round(t * 1e9), 1_000_000_000)
        return cls(int(sec), int(nanosec))

    @property
    def seconds(self) -> float:
        return self.sec + self.nanosec * 1e-9


def header(
    namespace: str, interface: str, schema: Struct, *, key_id: str, counter: int, stamp: Stamp
) -> bytes:
    """The part of the signing input before the request's fields (see :func:`signing_input`)."""
    if not 0 <= counter < 2**64:
        raise CanonicalError(f"counter {counter} does not fit uint64")
    out = bytearray(MAGIC)
    _lp(normalise_namespace(namespace), out)
    _lp(interface.strip("/"), out)
    _lp(schema.name, out)
    out += schema.fingerprint
    _lp(key_id, out)
    out += struct.pack(">QiI", counter, stamp.sec, stamp.nanosec)
    return bytes(out)


def signing_input(
    namespace: str,
    interface: str,
    schema: Struct,
    request: object,
    *,
    key_id: str,
    counter: int,
    stamp: Stamp,
) -> bytes:
    """What the MAC covers: the tag, the robot's namespace, the interface's ROS name (relative,
    as in :mod:`hopper_core.names`), the type and its fingerprint, the key id, the counter, the
    stamp, then ``request``'s fields under ``schema`` (which must not hold the authenticator)."""
    head = header(namespace, interface, schema, key_id=key_id, counter=counter, stamp=stamp)
    return head + encode(schema, request)


__all__ = [
    "MAGIC",
    "Array",
    "CanonicalError",
    "FieldType",
    "Primitive",
    "Stamp",
    "Struct",
    "Text",
    "encode",
    "header",
    "normalise_namespace",
    "parse_type",
    "signing_input",
]
