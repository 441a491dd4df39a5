"""SFR framework: access rules, hooks, bit views and loud unimplemented accesses."""

from __future__ import annotations

import logging

import pytest

from emulator.errors import UnimplementedPeripheral
from emulator.pic18.sfr import SfrFile, data, flag, pic18f452_file, reg, value


def _file(mode: str = "strict") -> SfrFile:
    return SfrFile([
        reg("CTRL", 0x10, 0x00, flag("EN", 7), flag("RO", 6, "r"), flag("WO", 5, "w"),
            flag("CLR", 4, "rc"), flag("TAG", 3, modelled=False), value("SEL", 0, 3)),
        data("BUF", 0x11),
    ], mode=mode)  # type: ignore[arg-type]


def test_sfr_reset_values_follow_datasheet_map() -> None:
    f = pic18f452_file()
    assert f["T0CON"].raw == 0xFF and f["PR2"].raw == 0xFF and f["INTCON2"].raw == 0xF5
    assert f["IPR1"].raw == 0xFF and f["TRISC"].raw == 0xFF and f.at(0xFC9).name == "SSPBUF"


def test_sfr_read_only_bit_ignores_firmware_write() -> None:
    f = _file()
    f.set_bit("CTRL", "RO")
    f.view.CTRL = 0x80
    assert f["CTRL"].raw == 0xC0


def test_sfr_write_only_bit_reads_zero() -> None:
    f = _file()
    f.view.CTRL = 0x20
    assert f["CTRL"].raw == 0x20 and f.view.CTRL == 0


def test_sfr_rc_bit_clears_on_zero_and_keeps_on_one() -> None:
    f = _file()
    f.view.CTRL = 0x10
    assert f.bit("CTRL", "CLR") == 0
    f.set_bit("CTRL", "CLR")
    f.view.CTRL = 0x10
    assert f.bit("CTRL", "CLR") == 1
    f.view.CTRLbits.CLR = 0
    assert f.bit("CTRL", "CLR") == 0


def test_sfr_unimplemented_bit_write_raises() -> None:
    f = pic18f452_file()
    with pytest.raises(UnimplementedPeripheral, match="T1CON"):
        f.view.T1CON = 0x40


def test_sfr_unmodelled_field_off_reset_raises_but_reset_value_ok() -> None:
    f = _file()
    f.view.CTRL = 0x00
    with pytest.raises(UnimplementedPeripheral, match="TAG"):
        f.view.CTRLbits.TAG = 1


def test_sfr_undeclared_register_or_bit_raises() -> None:
    f = pic18f452_file()
    with pytest.raises(UnimplementedPeripheral):
        _ = f.view.TXSTA
    with pytest.raises(UnimplementedPeripheral):
        f.view.SPBRG = 1
    with pytest.raises(UnimplementedPeripheral):
        _ = f.view.PIR1bits.NOPE
    with pytest.raises(UnimplementedPeripheral):
        f.view.PIR1bits.NOPE = 1


def test_sfr_warn_mode_logs_and_counts_instead_of_raising(caplog: pytest.LogCaptureFixture) -> None:
    f = _file("warn")
    with caplog.at_level(logging.WARNING, logger="emulator.sfr"):
        f.view.NOPE = 3
        f.view.CTRLbits.TAG = 1
    assert f.violations == 2 and "NOPE" in caplog.text


def test_sfr_value_wider_than_register_or_field_raises_value_error() -> None:
    f = _file()
    with pytest.raises(ValueError):
        f.view.BUF = 0x100
    with pytest.raises(ValueError):
        f.view.CTRLbits.SEL = 8


def test_sfr_bit_write_is_read_modify_write_through_hooks() -> None:
    f = _file()
    writes: list[tuple[int, int]] = []
    f.hook("CTRL", write=lambda old, new: writes.append((old, new)))
    f.view.CTRL = 0x02
    f.view.CTRLbits.EN = 1
    assert writes == [(0x00, 0x02), (0x02, 0x82)] and f.view.CTRLbits.SEL == 2


def test_sfr_read_hook_replaces_stored_value_and_raw_bypasses_it() -> None:
    f = _file()
    f.hook("BUF", read=lambda: 0x5A)
    f["BUF"].raw = 0x11
    assert f.view.BUF == 0x5A and f["BUF"].raw == 0x11
    with pytest.raises(ValueError, match="already"):
        f.hook("BUF", read=lambda: 0)


def test_sfr_write_hooks_chain_in_order() -> None:
    f = _file()
    order: list[str] = []
    f.hook("BUF", write=lambda o, n: order.append("a"))
    f.hook("BUF", write=lambda o, n: order.append("b"))
    f.view.BUF = 1
    assert order == ["a", "b"]


def test_sfr_multibit_field_gets_xc8_bit_aliases() -> None:
    f = pic18f452_file()
    f.view.T0CONbits.T0PS1 = 0
    assert f.field("T0CON", "T0PS") == 0b101 and f.view.ADCON0bits.GO_DONE == 0


def test_sfr_set_clear_bit_raw_fire_no_hooks() -> None:
    f = _file()
    f.hook("CTRL", write=lambda o, n: pytest.fail("hook fired"))
    f.set_bit("CTRL", "RO")
    f.set_field("CTRL", "SEL", 5)
    f.clear_bit("CTRL", "RO")
    assert f["CTRL"].raw == 0x05
