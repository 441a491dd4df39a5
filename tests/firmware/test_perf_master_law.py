"""law_si's positional build (every field given) equals the by-name build it short-cuts."""

from __future__ import annotations

from types import SimpleNamespace

from firmware.law_fixed import FixedLaw
from firmware.master import law_si
from firmware.master_record import LAW_FIELDS, LawValues
from firmware.reference import ControllerGains


def _by_name(si: dict[str, float]) -> LawValues:
    return LawValues(**{name: float(si[name]) for name in LAW_FIELDS if name in si})


def test_law_si_fixed_output_equals_by_name_build() -> None:
    law = FixedLaw(ControllerGains(), sensor="touch")
    out = law.step((700, 400, 512), -300, 250)
    assert law_si(out, s_hat=0.25) == _by_name({**out.si(), "s_hat": 0.25})


def test_law_si_some_fields_missing_leaves_them_nan() -> None:
    out = SimpleNamespace(e1=0.5, v=2)
    got = law_si(out, s_hat=1.0)
    assert repr(got) == repr(_by_name({"e1": 0.5, "v": 2.0, "s_hat": 1.0}))  # NaN != NaN
    assert got.e1 == 0.5 and got.v == 2.0 and got.s_hat == 1.0 and got.u1 != got.u1
