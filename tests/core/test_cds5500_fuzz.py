"""Property-based fuzzing of the CDS5500 streaming parser."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from hopper_core.protocol import cds5500 as p

FUZZ = settings(max_examples=200, deadline=None)

packets = st.builds(
    p.Packet,
    id=st.integers(0, 0xFE),
    code=st.integers(0, 0xFF),
    params=st.binary(max_size=40),
)
# Garbage with no FF FF pair cannot open a false frame in front of a real one.
no_header_garbage = st.binary(max_size=60).map(lambda b: b.replace(b"\xff\xff", b"\xff\x00"))


@FUZZ
@given(st.binary(max_size=600), st.lists(st.integers(1, 64), max_size=12))
def test_random_streams_never_raise(data: bytes, cuts: list[int]) -> None:
    parser = p.PacketParser()
    pos = 0
    for c in [*cuts, len(data)]:
        for pkt in parser.feed(data[pos : pos + c]):
            assert p.decode(pkt.encode()) == pkt  # everything emitted is a valid frame
        pos += c
    assert parser.pending <= len(data)


@FUZZ
@given(
    st.lists(st.tuples(no_header_garbage, packets), min_size=1, max_size=8),
    no_header_garbage,
    st.integers(1, 16),
)
def test_every_frame_buried_in_garbage_is_recovered(
    chunks: list[tuple[bytes, p.Packet]], tail: bytes, step: int
) -> None:
    stream = b"".join(g + pkt.encode() for g, pkt in chunks) + tail
    parser = p.PacketParser()
    got: list[p.Packet] = []
    for i in range(0, len(stream), step):
        got += parser.feed(stream[i : i + step])
    got += parser.flush()
    expected = [pkt for _, pkt in chunks]
    # every real frame comes out, in order (garbage may only add, never hide)
    it = iter(got)
    assert all(any(g == e for g in it) for e in expected)


@FUZZ
@given(
    st.lists(packets, min_size=2, max_size=6),
    st.data(),
)
def test_mutated_streams_recover_the_intact_frames(
    frames: list[p.Packet], data: st.DataObject
) -> None:
    """Truncate, corrupt or behead some frames; each intact frame is recovered (after the
    end-of-input flush a timeout triggers) unless a false frame with a valid checksum, made
    of damaged bytes, swallowed its start."""
    wire: list[bytes] = []
    intact: list[int] = []
    for k, pkt in enumerate(frames):
        raw = bytearray(pkt.encode())
        how = data.draw(st.sampled_from(["keep", "truncate", "flip", "drop_header"]))
        if how == "truncate":
            raw = raw[: data.draw(st.integers(1, len(raw) - 1))]
        elif how == "flip":
            i = data.draw(st.integers(2, len(raw) - 1))
            raw[i] ^= 1 << data.draw(st.integers(0, 7))
        elif how == "drop_header":
            raw = raw[1:]
        else:
            intact.append(k)
        wire.append(bytes(raw))
    parser = p.PacketParser()
    got = parser.feed(b"".join(wire)) + parser.flush()
    for k in intact:
        if frames[k] in got:
            continue
        # only a spurious checksum-valid frame overlapping it may hide it
        spurious = [g for g in got if g not in frames]
        assert spurious, f"frame {k} lost without a spurious frame to blame"
