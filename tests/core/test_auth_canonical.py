"""The canonical encoding: one byte string per request, never the same for two different ones."""

from __future__ import annotations

import array
import math
import re
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from hopper_core.auth import canonical
from hopper_core.auth.canonical import (
    MAGIC,
    Array,
    CanonicalError,
    FieldType,
    Primitive,
    Stamp,
    Struct,
    Text,
    encode,
    normalise_namespace,
    parse_type,
    signing_input,
)

# What rosidl's get_fields_and_field_types() gives for the interfaces that get signed (copied
# from the generated hopper_msgs, so this tier needs no ROS).
ROSIDL: dict[str, dict[str, str]] = {
    "hopper_msgs/ServoCommands": {
        "header": "std_msgs/Header",
        "commands": "sequence<hopper_msgs/ServoCommand>",
    },
    "hopper_msgs/ServoCommand": {
        "id": "uint8",
        "mode": "uint8",
        "goal": "double",
        "speed": "double",
        "torque_limit": "double",
        "torque_enable": "boolean",
    },
    "std_msgs/Header": {"stamp": "builtin_interfaces/Time", "frame_id": "string"},
    "builtin_interfaces/Time": {"sec": "int32", "nanosec": "uint32"},
    "hopper_msgs/SetServoTorque_Request": {"ids": "sequence<uint8>", "enable": "boolean"},
    "hopper_msgs/Hop_Goal": {
        "heading": "double",
        "target": "uint8",
        "charge_level": "double",
        "range": "double",
        "override_energy": "boolean",
    },
    "rcl_interfaces/Parameter": {"name": "string", "value": "rcl_interfaces/ParameterValue"},
    "rcl_interfaces/ParameterValue": {
        "type": "uint8",
        "bool_value": "boolean",
        "integer_value": "int64",
        "double_value": "double",
        "string_value": "string",
        "byte_array_value": "sequence<octet>",
        "bool_array_value": "sequence<boolean>",
        "integer_array_value": "sequence<int64>",
        "double_array_value": "sequence<double>",
        "string_array_value": "sequence<string>",
    },
}


def schema(name: str) -> Struct:
    return Struct.from_field_types(name, ROSIDL[name], ROSIDL.__getitem__)


def servo_commands(goal: float = 0.5) -> dict[str, Any]:
    return {
        "header": {"stamp": {"sec": 12, "nanosec": 500}, "frame_id": ""},
        "commands": [
            {
                "id": 1,
                "mode": 1,
                "goal": goal,
                "speed": 0.0,
                "torque_limit": math.nan,
                "torque_enable": True,
            },
            {
                "id": 2,
                "mode": 0,
                "goal": -0.25,
                "speed": 1.0,
                "torque_limit": 0.5,
                "torque_enable": True,
            },
        ],
    }


# ----- the schema ---------------------------------------------------------------------------------


def test_rosidl_type_strings_parse() -> None:
    s = schema("hopper_msgs/ServoCommands")
    assert [n for n, _ in s.fields] == ["header", "commands"]
    commands = dict(s.fields)["commands"]
    assert isinstance(commands, Array) and commands.fixed is None and commands.bound is None
    assert isinstance(commands.element, Struct) and commands.element.name.endswith("ServoCommand")
    nested = {"pkg/T": Struct("pkg/T", (("x", Primitive("int8")),))}
    assert parse_type("uint8[32]", nested.__getitem__) == Array(Primitive("uint8"), fixed=32)
    assert parse_type("sequence<double, 4>", nested.__getitem__) == Array(
        Primitive("double"), bound=4
    )
    assert parse_type("string<8>", nested.__getitem__) == Text(bound=8)
    assert parse_type("wstring", nested.__getitem__) == Text(wide=True)
    assert parse_type("sequence<pkg/T>", nested.__getitem__) == Array(nested["pkg/T"])
    with pytest.raises(CanonicalError, match="long double"):
        parse_type("long double", nested.__getitem__)


def test_the_fingerprint_follows_names_and_types() -> None:
    a = Struct("p/T", (("x", Primitive("uint16")),))
    assert a.fingerprint != Struct("p/T", (("y", Primitive("uint16")),)).fingerprint
    assert a.fingerprint != Struct("p/T", (("x", Primitive("int16")),)).fingerprint
    assert a.fingerprint == Struct("p/T", (("x", Primitive("uint16")),)).fingerprint
    with pytest.raises(CanonicalError, match="twice"):
        Struct("p/T", (("x", Primitive("uint8")), ("x", Primitive("uint8"))))


def test_without_drops_the_authenticator() -> None:
    s = Struct("p/Req", (("ids", Array(Primitive("uint8"))), ("auth", Text())))
    assert [n for n, _ in s.without("auth").fields] == ["ids"]
    with pytest.raises(CanonicalError, match="no field"):
        s.without("nope")


# ----- values ---------------------------------------------------------------------------------------


def test_a_known_encoding() -> None:
    s = schema("hopper_msgs/SetServoTorque_Request")
    assert encode(s, {"ids": [1, 2], "enable": True}) == b"\x00\x00\x00\x02\x01\x02\x01"
    header = schema("std_msgs/Header")
    raw = encode(header, {"stamp": {"sec": -1, "nanosec": 7}, "frame_id": "é"})
    assert raw == b"\xff\xff\xff\xff" + b"\x00\x00\x00\x07" + b"\x00\x00\x00\x02" + "é".encode()


def test_floats_are_exact_bytes() -> None:
    s = Struct("p/F", (("x", Primitive("double")),))
    assert encode(s, {"x": -0.0}) != encode(s, {"x": 0.0})
    quiet = struct.unpack(">d", bytes.fromhex("7ff8000000000000"))[0]
    payload = struct.unpack(">d", bytes.fromhex("7ff8000000000001"))[0]
    assert encode(s, {"x": quiet}) == bytes.fromhex("7ff8000000000000")
    assert encode(s, {"x": payload}) == bytes.fromhex("7ff8000000000001")
    assert encode(s, {"x": 1}) == encode(s, {"x": 1.0})  # an int for a double is that double
    f32 = Struct("p/F", (("x", Primitive("float")),))
    # A float32 field is rounded as DDS rounds it: the sender's 0.1 is the receiver's 0.1f.
    received = struct.unpack(">f", struct.pack(">f", 0.1))[0]
    assert encode(f32, {"x": 0.1}) == encode(f32, {"x": received})
    with pytest.raises(CanonicalError, match="does not fit float"):
        encode(f32, {"x": 1e300})


def test_what_rosidl_hands_over_encodes_like_plain_lists() -> None:
    s = Struct(
        "p/B", (("ids", Array(Primitive("uint8"))), ("mac", Array(Primitive("uint8"), fixed=2)))
    )
    plain = encode(s, {"ids": [1, 2], "mac": [3, 4]})
    assert encode(s, {"ids": array.array("B", [1, 2]), "mac": bytes([3, 4])}) == plain
    octet = Struct("p/O", (("b", Primitive("octet")),))
    assert encode(octet, {"b": b"\x07"}) == encode(octet, {"b": 7})


@dataclass
class _Goal:
    heading: float
    target: int
    charge_level: float
    range: float
    override_energy: bool


def test_a_dataclass_an_object_and_a_dict_encode_alike() -> None:
    s = schema("hopper_msgs/Hop_Goal")
    goal = _Goal(0.3, 0, 0.6, 0.0, True)
    assert encode(s, goal) == encode(s, vars(goal))


@pytest.mark.parametrize(
    ("field_type", "value", "words"),
    [
        (Primitive("uint8"), 256, "outside uint8"),
        (Primitive("int8"), -129, "outside int8"),
        (Primitive("uint64"), -1, "outside uint64"),
        (Primitive("uint8"), True, "expected an integer"),
        (Primitive("uint8"), 1.0, "expected an integer"),
        (Primitive("boolean"), 1, "expected a boolean"),
        (Primitive("double"), "1", "expected a number"),
        (Text(), b"x", "expected a string"),
        (Text(bound=2), "abc", "more than 2"),
        (Text(), "\ud800", "UTF-8"),
        (Array(Primitive("uint8"), bound=1), [1, 2], "more than 1"),
        (Array(Primitive("uint8"), fixed=32), [0] * 31, "expected 32"),
        (Array(Primitive("uint8")), "ab", "expected a sequence"),
    ],
)
def test_a_misfit_names_its_field(field_type: FieldType, value: object, words: str) -> None:
    s = Struct("p/T", (("f", field_type),))
    with pytest.raises(CanonicalError, match=words) as e:
        encode(s, {"f": value})
    assert str(e.value).startswith("f")
    with pytest.raises(Exception):  # noqa: B017 - the compiled encoder never takes it
        canonical._compile(s)({"f": value}, bytearray())


def test_a_missing_field_is_named() -> None:
    with pytest.raises(CanonicalError, match="'torque_enable'"):
        data = servo_commands()
        del data["commands"][1]["torque_enable"]
        encode(schema("hopper_msgs/ServoCommands"), data)


# ----- the signing input ----------------------------------------------------------------------------


def test_namespaces_have_one_spelling() -> None:
    assert normalise_namespace("") == normalise_namespace("/") == "/"
    assert normalise_namespace("hopper1") == normalise_namespace("/hopper1/") == "/hopper1"


def test_every_part_of_the_header_is_signed() -> None:
    s = schema("hopper_msgs/SetServoTorque_Request")
    req = {"ids": [], "enable": False}
    base = {"key_id": "k", "counter": 1, "stamp": Stamp(10, 0)}
    one = signing_input("/hopper1", "servo/set_torque", s, req, **base)  # type: ignore[arg-type]
    assert one.startswith(MAGIC)
    variants = [
        signing_input("/hopper2", "servo/set_torque", s, req, **base),  # type: ignore[arg-type]
        signing_input("/hopper1", "servo/clear_errors", s, req, **base),  # type: ignore[arg-type]
        signing_input("/hopper1", "servo/set_torque", Struct("x/Y", s.fields), req, **base),  # type: ignore[arg-type]
        signing_input(
            "/hopper1", "servo/set_torque", s, req, key_id="j", counter=1, stamp=Stamp(10, 0)
        ),
        signing_input(
            "/hopper1", "servo/set_torque", s, req, key_id="k", counter=2, stamp=Stamp(10, 0)
        ),
        signing_input(
            "/hopper1", "servo/set_torque", s, req, key_id="k", counter=1, stamp=Stamp(10, 1)
        ),
    ]
    assert len({one, *variants}) == 1 + len(variants)


def test_stamps() -> None:
    assert Stamp.from_seconds(1.5) == Stamp(1, 500_000_000)
    assert Stamp.from_seconds(-0.25) == Stamp(-1, 750_000_000)
    assert Stamp.from_seconds(2.9999999999) == Stamp(3, 0)
    with pytest.raises(CanonicalError):
        Stamp(2**31, 0)
    with pytest.raises(CanonicalError):
        Stamp(0, 1_000_000_000)
    with pytest.raises(CanonicalError):
        Stamp.from_seconds(math.inf)


# ----- properties: a decoder that inverts the encoding proves it injective ------------------------

_FMT = {
    "boolean": "?", "octet": "B", "uint8": "B", "int8": "b", "uint16": "H", "int16": "h",
    "uint32": "I", "int32": "i", "uint64": "Q", "int64": "q", "float": "f", "double": "d",
}  # fmt: skip


def _decode(t: FieldType, raw: bytes, at: int) -> tuple[Any, int]:
    if isinstance(t, Primitive):
        fmt = ">" + _FMT[t.type_name]
        if t.type_name == "boolean":
            assert raw[at] in (0, 1)
        if t.type_name in ("float", "double"):  # floats compared by their bits
            size = struct.calcsize(fmt)
            return raw[at : at + size], at + size
        (value,) = struct.unpack_from(fmt, raw, at)
        return value, at + struct.calcsize(fmt)
    if isinstance(t, Text):
        (n,) = struct.unpack_from(">I", raw, at)
        return raw[at + 4 : at + 4 + n].decode("utf-8"), at + 4 + n
    if isinstance(t, Array):
        if t.fixed is None:
            (n,) = struct.unpack_from(">I", raw, at)
            at += 4
        else:
            n = t.fixed
        out = []
        for _ in range(n):
            v, at = _decode(t.element, raw, at)
            out.append(v)
        return out, at
    fields = {}
    for name, ft in t.fields:
        fields[name], at = _decode(ft, raw, at)
    return fields, at


def decode(s: Struct, raw: bytes) -> Any:
    value, end = _decode(s, raw, 0)
    assert end == len(raw)
    return value


def _bits(t: FieldType, value: Any) -> Any:
    """A value as the decoder gives it back (floats as their bytes at the field's width)."""
    if isinstance(t, Primitive):
        if t.type_name in ("float", "double"):
            return struct.pack(">" + ("f" if t.type_name == "float" else "d"), value)
        return value
    if isinstance(t, Text):
        return value
    if isinstance(t, Array):
        return [_bits(t.element, v) for v in value]
    return {n: _bits(ft, value[n]) for n, ft in t.fields}


def _values(t: FieldType) -> st.SearchStrategy[Any]:
    if isinstance(t, Primitive):
        n = t.type_name
        if n == "boolean":
            return st.booleans()
        if n == "float":
            return st.floats(width=32, allow_nan=True)
        if n == "double":
            return st.floats(allow_nan=True) | st.sampled_from(
                [
                    struct.unpack(">d", bytes.fromhex(h))[0]
                    for h in ("7ff8000000000001", "fff8000000000000")
                ]
            )
        bits = {
            "octet": 8,
            "uint8": 8,
            "int8": 8,
            "uint16": 16,
            "int16": 16,
            "uint32": 32,
            "int32": 32,
            "uint64": 64,
            "int64": 64,
        }[n]
        if n.startswith("int"):
            return st.integers(-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
        return st.integers(0, 2**bits - 1)
    if isinstance(t, Text):
        return st.text(max_size=6 if t.bound is None else t.bound)
    if isinstance(t, Array):
        if t.fixed is not None:
            return st.lists(_values(t.element), min_size=t.fixed, max_size=t.fixed)
        return st.lists(_values(t.element), max_size=t.bound if t.bound is not None else 4)
    return st.fixed_dictionaries({n: _values(ft) for n, ft in t.fields})


_leaf: st.SearchStrategy[FieldType] = st.sampled_from([Primitive(p) for p in _FMT]) | st.builds(
    Text, st.booleans(), st.none() | st.integers(3, 8)
)


def _extend(inner: st.SearchStrategy[FieldType]) -> st.SearchStrategy[FieldType]:
    arrays = st.builds(
        lambda e, kind, n: Array(
            e, bound=n if kind == "bound" else None, fixed=n if kind == "fixed" else None
        ),
        inner,
        st.sampled_from(["open", "bound", "fixed"]),
        st.integers(0, 3),
    )
    structs = st.lists(inner, min_size=0, max_size=3).map(
        lambda ts: Struct("p/N", tuple((f"f{i}", t) for i, t in enumerate(ts)))
    )
    return arrays | structs


_types = st.recursive(_leaf, _extend, max_leaves=8)
schemas = st.lists(_types, min_size=1, max_size=4).map(
    lambda ts: Struct("p/Req", tuple((f"f{i}", t) for i, t in enumerate(ts)))
)


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_decoding_inverts_the_encoding(data: st.DataObject) -> None:
    """encode is injective on each schema: decode(encode(v)) gives v back, bit for bit."""
    s = data.draw(schemas)
    value = data.draw(_values(s))
    assert decode(s, encode(s, value)) == _bits(s, value)


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_the_compiled_encoder_gives_the_general_encoders_bytes(data: st.DataObject) -> None:
    """encode runs a compiled encoder first (the 50 Hz streams): same bytes as the general one."""
    s = data.draw(schemas)
    value = data.draw(_values(s))
    general, fast = bytearray(), bytearray()
    canonical._encode(s, value, general)
    canonical._compile(s)(value, fast)
    assert bytes(fast) == bytes(general)


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_two_different_requests_never_encode_alike(data: st.DataObject) -> None:
    s = data.draw(schemas)
    a, b = data.draw(_values(s)), data.draw(_values(s))
    assume(_bits(s, a) != _bits(s, b))
    assert encode(s, a) != encode(s, b)


@settings(max_examples=200, deadline=None)
@given(st.data())
def test_requests_of_two_schemas_never_share_a_signing_input(data: st.DataObject) -> None:
    """Same bytes under two schemas (a uint16 256 and a sequence of one byte, say) still sign
    differently: the schema's fingerprint is in the signing input."""
    s1, s2 = data.draw(schemas), data.draw(schemas)
    assume(s1.description != s2.description)
    stamp = Stamp(1, 2)
    one = signing_input("/", "x", s1, data.draw(_values(s1)), key_id="k", counter=1, stamp=stamp)
    two = signing_input("/", "x", s2, data.draw(_values(s2)), key_id="k", counter=1, stamp=stamp)
    assert one != two


# ----- the interface files, read without ROS --------------------------------------------------------

MSGS = Path(__file__).resolve().parents[2] / "hopper_msgs"
_BASIC = {"bool": "boolean", "byte": "octet", "float32": "float", "float64": "double"}


def _rosidl_type(spelled: str) -> str:
    """A .msg field type as rosidl's get_fields_and_field_types() spells it."""
    m = re.match(r"^([\w/]+)(<=\d+)?(\[(<=)?(\d*)\])?$", spelled)
    assert m, spelled
    base, string_bound, array, bounded, size = m.groups()
    base = _BASIC.get(base, base)
    if base[0].isupper():
        base = f"hopper_msgs/{base}"
    if string_bound:
        base = f"{base}<{string_bound[2:]}>"
    if array is None:
        return base
    if not size:
        return f"sequence<{base}>"
    return f"sequence<{base}, {size}>" if bounded else f"{base}[{size}]"


def interface_fields(path: Path) -> list[dict[str, str]]:
    """Each part of a .msg/.srv/.action file (split at ---) as field name -> rosidl type."""
    parts: list[dict[str, str]] = [{}]
    for line in path.read_text(encoding="utf-8").splitlines():
        text = line.split("#", 1)[0].strip()
        if text == "---":
            parts.append({})
        elif text and "=" not in text.split()[1]:
            spelled, name = text.split()[:2]
            parts[-1][name] = _rosidl_type(spelled)
    return parts


def test_the_copies_above_match_the_interface_files() -> None:
    for name, fields in ROSIDL.items():
        pkg, type_name = name.split("/")
        if pkg != "hopper_msgs":
            continue
        if type_name.endswith("_Request"):
            declared = interface_fields(MSGS / "srv" / f"{type_name[:-8]}.srv")[0]
        elif type_name.endswith("_Goal"):
            declared = interface_fields(MSGS / "action" / f"{type_name[:-5]}.action")[0]
        else:
            declared = interface_fields(MSGS / "msg" / f"{type_name}.msg")[0]
        # The copies above are the signed parts as the schema sees them: without `auth`, which
        # every signed part declares last (tests/test_auth_interfaces.py).
        if "auth" in declared:
            assert list(declared)[-1] == "auth" and declared["auth"] == "hopper_msgs/Authenticator"
            declared = {k: v for k, v in declared.items() if k != "auth"}
        assert declared == fields, name


def test_the_authenticator_message_has_the_fields_the_core_reads() -> None:
    declared = interface_fields(MSGS / "msg" / "Authenticator.msg")[0]
    assert declared == {
        "key_id": "string",
        "counter": "uint64",
        "stamp": "builtin_interfaces/Time",
        "mac": "uint8[32]",
    }


def test_every_hopper_msgs_interface_has_a_schema() -> None:
    known = {k: v for k, v in ROSIDL.items() if not k.startswith("hopper_msgs/")}

    def resolve(type_name: str) -> dict[str, str]:
        if type_name in known:
            return known[type_name]
        pkg, name = type_name.split("/")
        assert pkg == "hopper_msgs", type_name
        return interface_fields(MSGS / "msg" / f"{name}.msg")[0]

    files = sorted(MSGS.glob("*/*.msg")) + sorted(MSGS.glob("*/*.srv"))
    files += sorted(MSGS.glob("*/*.action"))
    assert len(files) >= 20
    for path in files:
        first = interface_fields(path)[0]  # the message, the request, the goal
        s = Struct.from_field_types(f"hopper_msgs/{path.stem}", first, resolve)
        assert s.fingerprint and [n for n, _ in s.fields] == list(first)
