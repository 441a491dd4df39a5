"""CCP PWM: period and duty from the datasheet formulas; pin and timer gating."""

from __future__ import annotations

import pytest

from emulator.clock import ManualClock
from emulator.errors import UnimplementedPeripheral
from emulator.pic18.ccp import Ccp
from emulator.pic18.sfr import SfrFile, pic18f452_file
from emulator.pic18.timer2 import Timer2


def _pwm(n: int = 1) -> tuple[SfrFile, Ccp]:
    regs, clock = pic18f452_file(), ManualClock()
    t2 = Timer2(regs, clock)
    ccp = Ccp(regs, t2, n=n)
    r = regs.view
    r.PR2 = 124  # 10 MHz Fcy / (125 * 4) = 20 kHz with 1:4
    r.T2CON = 0x05  # on, 1:4
    r.TRISCbits.TRISC2 = 0
    r.TRISCbits.TRISC1 = 0
    return regs, ccp


def _set_duty(regs: SfrFile, n: int, dc: int) -> None:
    regs.view.__setattr__(f"CCPR{n}L", dc >> 2)
    regs.view.__setattr__(f"CCP{n}CON", 0x0C | (dc & 3) << 4)


def test_ccp_pwm_period_is_pr2_plus_1_times_prescale_cycles() -> None:
    regs, ccp = _pwm()
    assert ccp.period_cycles() == 125 * 4 and ccp.frequency_hz(10_000_000) == 20_000


@pytest.mark.parametrize(("dc", "fraction"), [(0, 0.0), (250, 0.5), (125, 0.25), (499, 499 / 500),
                                              (1023, 1.0)])
def test_ccp_duty_fraction_is_10bit_dc_over_4_pr2_plus_1(dc: int, fraction: float) -> None:
    regs, ccp = _pwm()
    _set_duty(regs, 1, dc)
    assert ccp.duty_fraction() == pytest.approx(fraction) and ccp.duty_value() == dc


def test_ccp_duty_time_uses_tosc_times_prescale() -> None:
    regs, ccp = _pwm()
    _set_duty(regs, 1, 250)
    assert ccp.duty_cycles() == 250 * 4 / 4


def test_ccp2_uses_its_own_registers_and_rc1() -> None:
    regs, ccp2 = _pwm(2)
    _set_duty(regs, 2, 100)
    assert ccp2.duty_fraction() == pytest.approx(0.2)
    regs.view.TRISCbits.TRISC1 = 1
    assert ccp2.duty_fraction() == 0.0


def test_ccp_tristated_pin_or_stopped_timer2_gives_zero() -> None:
    regs, ccp = _pwm()
    _set_duty(regs, 1, 250)
    regs.view.TRISCbits.TRISC2 = 1
    assert ccp.duty_fraction() == 0.0
    regs.view.TRISCbits.TRISC2 = 0
    regs.view.T2CONbits.TMR2ON = 0
    assert ccp.duty_fraction() == 0.0


def test_ccp_capture_compare_modes_raise_unimplemented() -> None:
    regs, ccp = _pwm()
    with pytest.raises(UnimplementedPeripheral, match="capture"):
        regs.view.CCP1CON = 0x04
