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


def _wire_spans(wire: bytes, got: list[p.Packet]) -> list[tuple[int, int]]:
    """Where in ``wire`` each emitted frame lay, as ``[start, end)``.

    The parser keeps a suffix of its input and emits the leftmost whole frame with a good
    checksum, so each frame is the first match of its encoding after the previous one.
    """
    spans: list[tuple[int, int]] = []
    pos = 0
    for g in got:
        raw = g.encode()
        at = wire.find(raw, pos)
        assert at >= 0, f"{g} emitted but not on the wire after byte {pos}"
        spans.append((at, at + len(raw)))
        pos = at + len(raw)
    return spans


def _assert_intact_frames_recovered(
    frames: list[p.Packet], wire: list[bytes], intact: list[int]
) -> None:
    """Each intact frame comes out from its own bytes unless the parser had to consume its
    start: a frame it emitted from elsewhere (damaged bytes, or a truncated frame completed by
    the next frame's bytes, which may even equal a sent frame) began before and ended inside
    it. Nothing else may hide an intact frame."""
    stream = b"".join(wire)
    parser = p.PacketParser()
    got = parser.feed(stream) + parser.flush()
    spans = _wire_spans(stream, got)
    offsets = [sum(len(w) for w in wire[:k]) for k in range(len(wire))]
    for k in intact:
        a, b = offsets[k], offsets[k] + len(wire[k])
        if (a, b) in spans:
            assert got[spans.index((a, b))] == frames[k]
            continue
        swallowers = [(s, e) for s, e in spans if s < a < e]
        assert swallowers, f"frame {k} at bytes {a}..{b} lost with nothing emitted over its start"


def test_a_truncated_frame_completed_by_the_next_header_swallows_it() -> None:
    """CI case: frame 2 cut just before its checksum 0xFF; the next header's first 0xFF
    completes it into a copy of frame 2, so frame 3 loses its header and cannot be found."""
    frames = [
        p.Packet(0, 1),
        p.Packet(0, 0),
        p.Packet(14, 255, bytes(7) + b"\xe9"),
        p.Packet(0, 0),
    ]
    assert frames[2].encode()[-1] == 0xFF
    wire = [frames[0].encode(), frames[1].encode()[:1], frames[2].encode()[:13]]
    wire.append(frames[3].encode())
    parser = p.PacketParser()
    assert parser.feed(b"".join(wire)) + parser.flush() == [frames[0], frames[2]]
    _assert_intact_frames_recovered(frames, wire, intact=[0, 3])


@FUZZ
@given(
    st.lists(packets, min_size=2, max_size=6),
    st.data(),
)
def test_mutated_streams_recover_the_intact_frames(
    frames: list[p.Packet], data: st.DataObject
) -> None:
    """Truncate, corrupt or behead some frames; each intact frame is recovered (after the
    end-of-input flush a timeout triggers) unless a frame emitted from other bytes swallowed
    its start."""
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
    _assert_intact_frames_recovered(frames, wire, intact)
