"""ADC on a manual clock: GO -> DONE after 12 TAD, ADIF, both justifications, abort, errors."""

from __future__ import annotations

import logging

import pytest

from emulator.clock import ManualClock
from emulator.errors import UnimplementedPeripheral
from emulator.pic18.adc import Adc
from emulator.pic18.sfr import SfrFile, pic18f452_file

FOSC = 40_000_000
ADCON0_FOSC64_AN1_ON = 0x80 | (1 << 3) | 0x01  # ADCS1:0 = 10 (with ADCS2 = 1: Fosc/64), CHS = 1
ADCON1_RIGHT_FOSC64 = 0xC0 | 0x0E  # ADFM, ADCS2, AN0 analog only (VDD/VSS)
ADCON1_LEFT_FOSC64 = 0x40 | 0x00


def _adc(adcon1: int = ADCON1_RIGHT_FOSC64) -> tuple[SfrFile, ManualClock, Adc]:
    regs, clock = pic18f452_file(), ManualClock()
    adc = Adc(regs, clock, fosc_hz=FOSC)
    regs.view.ADCON1 = adcon1
    regs.view.ADCON0 = ADCON0_FOSC64_AN1_ON
    return regs, clock, adc


def test_adc_conversion_takes_12_tad_then_clears_go_and_sets_adif() -> None:
    regs, clock, adc = _adc()
    assert adc.conversion_cycles() == 12 * 64 // 4  # TAD = 64 Tosc = 1.6 us -> 192 cycles
    adc.set_input_counts(1, 700)
    regs.view.ADCON0bits.GO = 1
    clock.advance(191)
    assert regs.view.ADCON0bits.GO_DONE == 1 and regs.bit("PIR1", "ADIF") == 0
    clock.advance(1)
    assert regs.view.ADCON0bits.DONE == 0 and regs.bit("PIR1", "ADIF") == 1


def test_adc_right_justified_result_registers() -> None:
    regs, clock, adc = _adc(ADCON1_RIGHT_FOSC64)
    adc.set_input_counts(1, 0x2C5)
    regs.view.ADCON0bits.GO = 1
    clock.advance(adc.conversion_cycles())
    assert (regs.view.ADRESH, regs.view.ADRESL) == (0x02, 0xC5)


def test_adc_left_justified_result_registers() -> None:
    regs, clock, adc = _adc(ADCON1_LEFT_FOSC64)
    adc.set_input_counts(1, 0x2C5)
    regs.view.ADCON0bits.GO = 1
    clock.advance(adc.conversion_cycles())
    assert (regs.view.ADRESH, regs.view.ADRESL) == (0x2C5 >> 2, (0x2C5 & 3) << 6)


def test_adc_samples_input_when_go_is_set() -> None:
    regs, clock, adc = _adc()
    adc.set_input_counts(1, 100)
    regs.view.ADCON0bits.GO = 1
    adc.set_input_counts(1, 900)
    clock.advance(adc.conversion_cycles())
    assert regs.view.ADRESL == 100


def test_adc_channel_select_picks_input() -> None:
    regs, clock, adc = _adc()
    adc.set_input_counts(0, 11)
    adc.set_input_counts(1, 22)
    regs.view.ADCON0bits.CHS = 0
    regs.view.ADCON0bits.GO = 1
    clock.advance(adc.conversion_cycles())
    assert regs.view.ADRESL == 11


def test_adc_clearing_go_aborts_and_keeps_previous_result() -> None:
    regs, clock, adc = _adc()
    adc.set_input_counts(1, 5)
    regs.view.ADCON0bits.GO = 1
    clock.advance(10)
    regs.view.ADCON0bits.GO = 0
    clock.advance(1000)
    assert regs.view.ADRESL == 0 and regs.bit("PIR1", "ADIF") == 0 and not adc.busy


@pytest.mark.parametrize(("adcs2", "adcs", "tosc"), [(0, 0, 2), (0, 1, 8), (0, 2, 32), (1, 0, 4),
                                                      (1, 1, 16), (1, 2, 64)])
def test_adc_conversion_clock_select_sets_tad(adcs2: int, adcs: int, tosc: int) -> None:
    regs, clock, adc = _adc()
    regs.view.ADCON1bits.ADCS2 = adcs2
    regs.view.ADCON0bits.ADCS = adcs
    assert adc.conversion_cycles() == 12 * tosc // 4


def test_adc_internal_rc_uses_typical_4us_tad() -> None:
    regs, clock, adc = _adc()
    regs.view.ADCON0bits.ADCS = 3
    assert adc.conversion_cycles() == 480


def test_adc_short_tad_is_logged(caplog: pytest.LogCaptureFixture) -> None:
    regs, clock, adc = _adc()
    regs.view.ADCON1bits.ADCS2 = 0  # Fosc/32 at 40 MHz: TAD = 0.8 us < 1.6 us
    with caplog.at_level(logging.WARNING, logger="emulator.adc"):
        regs.view.ADCON0bits.GO = 1
    assert adc.tad_warnings == 1 and "minimum" in caplog.text


def test_adc_go_with_adon_clear_starts_nothing() -> None:
    regs, clock, adc = _adc()
    regs.view.ADCON0 = 0x80
    regs.view.ADCON0bits.GO = 1
    clock.advance(10_000)
    assert regs.view.ADCON0bits.GO == 1 and regs.bit("PIR1", "ADIF") == 0


def test_adc_external_vref_configuration_raises() -> None:
    regs, clock, adc = _adc()
    with pytest.raises(UnimplementedPeripheral, match="VREF"):
        regs.view.ADCON1 = 0x81


def test_adc_volts_quantise_to_counts_and_clamp() -> None:
    regs, clock, adc = _adc()
    adc.set_input_volts(2, 2.5)
    assert adc.input_counts(2) == 512
    adc.set_input_volts(2, 7.0)
    assert adc.input_counts(2) == 1023
    with pytest.raises(ValueError):
        adc.set_input_counts(8, 0)
