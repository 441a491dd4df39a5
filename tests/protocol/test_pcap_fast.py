"""protocol/pcap.py's struct record image against the construct ``Record`` definition."""

from __future__ import annotations

import pytest
from construct import ConstructError
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.pcap import PSEUDO_HEADER_LEN, Record, record_image


def _construct(sec: int, nsec: int, bus: int, flags: int, wire: bytes) -> bytes:
    n = PSEUDO_HEADER_LEN + len(wire)
    packet = {"bus": bus, "flags": flags, "wire": wire}
    return bytes(Record.build(
        {"ts_sec": sec, "ts_nsec": nsec, "incl_len": n, "orig_len": n, "packet": packet}))


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 999_999_999), st.integers(0, 255),
       st.sampled_from([0, 1, 2**32 - 1]), st.binary(min_size=1, max_size=20))
def test_record_image_any_packet_equals_construct_build(
    sec: int, nsec: int, bus: int, flags: int, wire: bytes
) -> None:
    n = PSEUDO_HEADER_LEN + len(wire)
    assert record_image(sec, nsec, n, bus, flags, wire) == _construct(sec, nsec, bus, flags, wire)


def test_record_image_seconds_beyond_u32_raise_construct_error() -> None:
    with pytest.raises(ConstructError):
        record_image(2**32, 0, 6, 0, 0, b"\x20")
