from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.pec import Pec, pec


def test_pec_check_string_matches_crc8_smbus_catalogue() -> None:
    # CRC-8/SMBUS catalogue check value over ASCII "123456789".
    assert pec(b"123456789") == 0xF4


def test_pec_empty_input_is_init_zero() -> None:
    assert pec(b"") == 0x00


def test_pec_appending_pec_byte_gives_zero_remainder() -> None:
    data = b"\x20\x01\x05\x01\x00\x18"
    assert pec(data + bytes([pec(data)])) == 0


@settings(max_examples=50, deadline=None)
@given(st.binary(max_size=32), st.binary(max_size=32))
def test_pec_incremental_split_anywhere_equals_whole(a: bytes, b: bytes) -> None:
    p = Pec()
    for byte in a:
        p.update(byte)
    p.update(b)
    assert p.value == pec(a + b)
    assert p.matches(pec(a + b))


def test_pec_copy_is_independent_of_original() -> None:
    p = Pec(b"\x20")
    q = p.copy()
    q.update(0x01)
    assert p.value == pec(b"\x20") and q.value == pec(b"\x20\x01")


def test_pec_reset_starts_a_new_transaction() -> None:
    p = Pec(b"abc")
    p.reset()
    assert p.value == 0


def test_pec_update_non_byte_int_raises() -> None:
    with pytest.raises(ValueError, match="byte"):
        Pec().update(256)
