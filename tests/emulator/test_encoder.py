"""Encoder input: LS7083 UP pulses on T0CKI, DOWN on T13CKI, position = TMR0 - TMR1."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.pic18.device import PIC18F452

COUNT_MASK = 0xFFFF


def _slave() -> PIC18F452:
    mcu = PIC18F452()
    mcu.sfr.T0CON = 0xB8  # on, 16-bit, T0CKI, no prescaler
    mcu.sfr.T1CON = 0x83  # RD16, TMR1CS, on
    return mcu


def _position(mcu: PIC18F452) -> int:
    up = mcu.sfr.TMR0L | mcu.sfr.TMR0H << 8
    down = mcu.sfr.TMR1L | mcu.sfr.TMR1H << 8
    return (up - down) & COUNT_MASK


def test_encoder_feed_counts_drives_timer0_up_and_timer1_down() -> None:
    mcu = _slave()
    mcu.encoder.feed_counts(120, 20)
    assert (mcu.timer0.count(), mcu.timer1.count()) == (120, 20) and _position(mcu) == 100


def test_encoder_feed_position_sends_differences_after_origin() -> None:
    mcu = _slave()
    mcu.encoder.feed_position(1000)
    mcu.encoder.feed_position(1048)
    mcu.encoder.feed_position(1040)
    assert (mcu.encoder.up_total, mcu.encoder.down_total) == (48, 8) and _position(mcu) == 40


def test_encoder_overflow_sets_tmr0if_and_requests_interrupt_check() -> None:
    mcu = _slave()
    mcu.encoder.feed_counts(65536 + 5, 0)
    assert mcu.regs.bit("INTCON", "TMR0IF") == 1 and mcu.timer0.count() == 5
    assert mcu._irq_dirty


def test_encoder_timer_in_internal_mode_ignores_pulses() -> None:
    mcu = PIC18F452()
    mcu.sfr.T0CON = 0x88  # internal clock
    mcu.encoder.feed_counts(50, 0)
    assert mcu.timer0.count() == 0


@settings(max_examples=30, deadline=None)
@given(st.lists(st.integers(min_value=-3000, max_value=3000), min_size=1, max_size=20))
def test_encoder_position_tracks_plant_count_modulo_16_bits(steps: list[int]) -> None:
    mcu = _slave()
    pos = 0
    mcu.encoder.feed_position(pos)
    for d in steps:
        pos += d
        mcu.encoder.feed_position(pos)
    assert _position(mcu) == pos & COUNT_MASK
