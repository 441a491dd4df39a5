"""Filtered write hooks (``changed=`` / ``rising=``) are called for exactly the writes they name."""

from __future__ import annotations

import pytest

from emulator.pic18.device import PIC18F452
from emulator.pic18.sfr import SfrFile, flag, reg, value


def _file() -> SfrFile:
    return SfrFile([reg("CTRL", 0x10, 0x00, flag("EN", 7), flag("IF", 0), value("SEL", 1, 3))])


def _calls(f: SfrFile, **filt: int) -> list[tuple[int, int]]:
    seen: list[tuple[int, int]] = []
    f.hook("CTRL", write=lambda o, n: seen.append((o, n)), **filt)
    return seen


def test_write_hook_changed_filter_skips_writes_leaving_its_bits_alone() -> None:
    f = _file()
    seen = _calls(f, changed=0x01)
    f.view.CTRLbits.EN = 1      # IF unchanged: no call
    f.view.CTRL = 0x81          # IF 0 -> 1
    f.view.CTRLbits.IF = 1      # unchanged
    f.view.CTRLbits.IF = 0      # 1 -> 0
    assert seen == [(0x80, 0x81), (0x81, 0x80)]


def test_write_hook_rising_filter_skips_writes_that_only_clear() -> None:
    f = _file()
    seen = _calls(f, rising=0xFF)
    f.view.CTRL = 0x83
    f.view.CTRLbits.IF = 0
    f.view.CTRL = 0x02          # clears EN and IF only
    f.view.CTRLbits.EN = 1
    assert seen == [(0x00, 0x83), (0x02, 0x82)]


def test_write_hooks_mixed_filters_each_called_as_if_alone_in_order() -> None:
    f = _file()
    order: list[str] = []
    f.hook("CTRL", write=lambda o, n: order.append("always"))
    f.hook("CTRL", write=lambda o, n: order.append("if-changed"), changed=0x01)
    f.hook("CTRL", write=lambda o, n: order.append("rising"), rising=0xFF)
    f.view.CTRLbits.EN = 0      # nothing changes
    f.view.CTRLbits.IF = 1
    f.view.CTRLbits.IF = 0
    assert order == ["always", "always", "if-changed", "rising", "always", "if-changed"]


def test_write_hook_filter_without_write_hook_is_refused() -> None:
    with pytest.raises(ValueError, match="filter"):
        _file().hook("CTRL", changed=0x01)


def test_device_irq_hook_clearing_write_owes_no_check_setting_write_does() -> None:
    mcu = PIC18F452()
    mcu.sfr.PIE1bits.SSPIE = 1
    mcu._irq_dirty = False
    mcu.sfr.PIE1bits.SSPIE = 0
    assert not mcu._irq_dirty
    mcu.sfr.PIE1bits.SSPIE = 1
    assert mcu._irq_dirty
