"""Special-function registers declared as data, with firmware- and peripheral-side access.

Why: firmware talks to the device model only through SFRs, exactly as C firmware does through
XC8's ``T0CON`` / ``PIR1bits.SSPIF``. Declaring every register and bit (Renode's ``WithFlag`` /
``WithValueField`` / ``WithReservedBits`` style) makes an unmodelled feature loud: touching an
undeclared register or bit, writing 1 to an unimplemented bit, or moving a declared-but-unmodelled
field away from its reset value raises :class:`~emulator.errors.UnimplementedPeripheral` (in
``mode="warn"`` it is logged on ``emulator.sfr`` and counted in ``SfrFile.violations`` instead).

Firmware side (``view = regs.view``, exposed as ``mcu.sfr``)::

    r = mcu.sfr
    r.T0CON = 0x81              # whole-register write: access rules, then write hooks
    x = r.ADRESH                # whole-register read: read hook if any, else the stored value
    r.SSPCON2bits.SEN = 1       # field write = read-modify-write of the register (+ hooks)
    if r.PIR1bits.SSPIF: ...    # field read = register read (+ read hook), shifted and masked

Access rules per field: ``rw``; ``r`` (firmware writes ignored, as on the chip); ``w`` (reads 0);
``rc`` (firmware can only clear: writing 0 clears, writing 1 keeps). Values outside a register's
or field's width raise ``ValueError``. Multi-bit fields get XC8-style per-bit aliases
(``T0PS`` -> ``T0PS0..T0PS2``); explicit aliases (``GIEH`` for ``GIE``) may overlap.

Peripheral side (no hooks fire, no access rules apply)::

    reg = regs["TMR0L"]         # a Register; KeyError-free: unknown names raise Unimplemented...
    reg.raw                     # stored 8-bit value, read/write
    regs.set_bit("PIR1", "SSPIF"); regs.clear_bit("PIR1", "SSPIF"); regs.bit("PIR1", "SSPIF")
    regs.field("ADCON0", "CHS"); regs.set_field("SSPSTAT", "BF", 1)
    regs.hook("SSPBUF", read=fn_read, write=fn_write)

Hooks: ``read() -> int`` replaces the stored value as what firmware sees (SSPBUF, TMR0L, PORTx);
``write(old, new)`` runs after the new value is stored (``new`` already merged per access rules;
the hook may overwrite ``reg.raw``). A register has at most one read hook; write hooks chain in
the order they were added. A write hook may say which writes it cares about
(``changed=mask``: a bit of the mask changed; ``rising=mask``: a bit of the mask went 0 -> 1);
it is then not called for the others, which saves a call on writes nobody acts on (clearing
SSPIF in every MSSP interrupt, for instance).

Peripheral convention: each peripheral class takes ``(regs: SfrFile, sched: Scheduler)`` plus
keyword options, attaches its hooks in ``__init__`` and has ``reset()``. The PIC18F452 map is
:func:`pic18f452_registers`; :func:`pic18f452_file` builds a fresh file from it.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Literal

from emulator.errors import UnimplementedPeripheral

REG_WIDTH = 8
REG_MASK = (1 << REG_WIDTH) - 1

Access = Literal["rw", "r", "w", "rc"]
Mode = Literal["strict", "warn"]
ReadHook = Callable[[], int]
WriteHook = Callable[[int, int], None]

_log = logging.getLogger("emulator.sfr")


@dataclass(frozen=True, slots=True)
class Field:
    """A named bit field. ``modelled=False``: stored, but moving it off reset is a violation."""

    name: str
    pos: int
    width: int = 1
    access: Access = "rw"
    modelled: bool = True

    @property
    def mask(self) -> int:
        return ((1 << self.width) - 1) << self.pos


@dataclass(frozen=True, slots=True)
class RegisterSpec:
    """One SFR as data: bits not covered by any field are unimplemented (read 0)."""

    name: str
    address: int
    reset: int
    fields: tuple[Field, ...]


def flag(name: str, pos: int, access: Access = "rw", *, modelled: bool = True) -> Field:
    return Field(name, pos, 1, access, modelled)


def value(name: str, pos: int, width: int, access: Access = "rw", *,
          modelled: bool = True) -> Field:
    return Field(name, pos, width, access, modelled)


def reg(name: str, address: int, reset: int, *fields: Field) -> RegisterSpec:
    return RegisterSpec(name, address, reset, tuple(fields))


def data(name: str, address: int, reset: int = 0) -> RegisterSpec:
    """A plain 8-bit data register (TMR2, PR2, SSPADD...): one rw field named like it."""
    return RegisterSpec(name, address, reset, (Field(name, 0, REG_WIDTH),))


def port_bits(prefix: str, count: int = REG_WIDTH) -> tuple[Field, ...]:
    return tuple(flag(f"{prefix}{i}", i) for i in range(count))


@dataclass(frozen=True, slots=True)
class _HookEntry:
    """One write hook and the writes it is called for (``always``, or its masks)."""

    hook: WriteHook
    always: bool
    changed: int
    rising: int


class Register:
    """Run-time state of one SFR. ``read``/``write`` are the firmware path; ``raw`` is not."""

    __slots__ = (
        "name", "address", "reset_value", "raw", "fields", "read_hook", "write_hook", "bits",
        "_file", "_keep", "_wmask", "_rcmask", "_rmask", "_badmask", "_chk", "_umask", "_ureset",
        "_hooks", "hook_always", "hook_changed", "hook_rising", "_plain",
    )

    def __init__(self, spec: RegisterSpec, file: SfrFile) -> None:
        self.name = spec.name
        self.address = spec.address
        self.reset_value = spec.reset & REG_MASK
        self.raw = self.reset_value
        self.read_hook: ReadHook | None = None
        #: The write hooks as one callable (None: no hook), called when the union filter passes.
        self.write_hook: WriteHook | None = None
        self._hooks: list[_HookEntry] = []
        #: Union of the hooks' filters: some hook takes every write, or a write changing a bit
        #: of ``hook_changed``, or setting a bit of ``hook_rising``.
        self.hook_always = False
        self.hook_changed = 0
        self.hook_rising = 0
        self._file = file
        fields: dict[str, Field] = {}
        access_of: dict[int, Access] = {}
        umask = 0
        for f in _with_bit_aliases(spec.fields):
            if f.name in fields:
                raise ValueError(f"{spec.name}: duplicate field {f.name}")
            if f.pos < 0 or f.pos + f.width > REG_WIDTH:
                raise ValueError(f"{spec.name}.{f.name}: bits outside the register")
            fields[f.name] = f
            for b in range(f.pos, f.pos + f.width):
                if access_of.setdefault(b, f.access) != f.access:
                    raise ValueError(f"{spec.name}.{f.name}: bit {b} has conflicting access")
            if not f.modelled:
                umask |= f.mask
        self.fields = fields
        bits_of = {a: sum(1 << b for b, acc in access_of.items() if acc == a)
                   for a in ("rw", "r", "w", "rc")}
        self._wmask = bits_of["rw"] | bits_of["w"]
        self._rcmask = bits_of["rc"]
        self._keep = REG_MASK & ~(self._wmask | self._rcmask)
        self._rmask = REG_MASK & ~bits_of["w"]
        self._badmask = REG_MASK & ~sum(1 << b for b in access_of)
        self._chk = self._badmask | ~REG_MASK  # ~REG_MASK catches negatives and values > 0xFF
        if self.reset_value & self._badmask:
            raise ValueError(f"{spec.name}: reset value sets unimplemented bits")
        self._umask = umask
        self._ureset = self.reset_value & umask
        #: Every bit plain read/write: a (checked) written value is stored as it is.
        self._plain = self._keep == 0 and self._rcmask == 0 and self._wmask == REG_MASK
        self.bits: Any = _make_bits_view(self)

    # -- firmware path --------------------------------------------------------------------------
    def read(self) -> int:
        h = self.read_hook
        if h is None:
            return self.raw & self._rmask
        return h()

    def view_get(self, _view: object) -> int:
        """``read`` as a property getter of the view (one Python call on the hot path)."""
        h = self.read_hook
        if h is None:
            return self.raw & self._rmask
        return h()

    def write(self, value: int) -> None:
        if value & self._chk:  # one test on the hot path: out of range or unimplemented bits
            value = self._refuse(value)
        if (value & self._umask) != self._ureset:
            names = [f.name for f in self.fields.values()
                     if not f.modelled and (value ^ self.reset_value) & f.mask]
            self._file.violation(f"{self.name}: field(s) {', '.join(names)} not modelled "
                                 "(only the reset value is supported)")
        old = self.raw
        new = value if self._plain else \
            (old & self._keep) | (value & self._wmask) | (old & value & self._rcmask)
        self.raw = new
        h = self.write_hook
        if h is not None and (self.hook_always or (old ^ new) & self.hook_changed
                              or new & ~old & self.hook_rising):
            h(old, new)

    def _refuse(self, value: int) -> int:
        if not 0 <= value <= REG_MASK:
            raise ValueError(f"{self.name}: {value!r} does not fit {REG_WIDTH} bits")
        self._file.violation(f"{self.name}: write 0x{value:02X} sets unimplemented bits "
                             f"0x{value & self._badmask:02X}")
        return value & ~self._badmask

    # -- peripheral helpers ---------------------------------------------------------------------
    def add_write_hook(self, hook: WriteHook, *, changed: int | None = None,
                       rising: int | None = None) -> None:
        """Chain ``hook`` after the others. With ``changed`` and/or ``rising`` it runs only for
        a write that changes a bit of ``changed`` or sets (0 -> 1) a bit of ``rising``."""
        always = changed is None and rising is None
        entry = _HookEntry(hook, always, changed or 0, rising or 0)
        self._hooks.append(entry)
        self.hook_always = self.hook_always or always
        self.hook_changed |= entry.changed
        self.hook_rising |= entry.rising
        if len(self._hooks) == 1:
            self.write_hook = hook  # the register's filter is this hook's filter
            return
        entries = tuple(self._hooks)

        def chained(old: int, new: int) -> None:
            changes, rises = old ^ new, new & ~old
            for e in entries:
                if e.always or changes & e.changed or rises & e.rising:
                    e.hook(old, new)

        self.write_hook = chained

    def field(self, name: str) -> Field:
        f = self.fields.get(name)
        if f is None:
            raise UnimplementedPeripheral(f"{self.name}: no bit field {name!r}")
        return f

    def reset(self) -> None:
        self.raw = self.reset_value

    def __repr__(self) -> str:
        return f"<Register {self.name} @0x{self.address:03X} = 0x{self.raw:02X}>"


def _with_bit_aliases(fields: Iterable[Field]) -> list[Field]:
    """XC8 also names each bit of a multi-bit field (T0PS -> T0PS0, T0PS1, T0PS2)."""
    out = list(fields)
    names = {f.name for f in out}
    for f in list(out):
        if f.width > 1 and f.width < REG_WIDTH:
            for i in range(f.width):
                alias = f"{f.name}{i}"
                if alias not in names:
                    out.append(Field(alias, f.pos + i, 1, f.access, f.modelled))
                    names.add(alias)
    return out


def _make_bits_view(register: Register) -> Any:
    """A tiny class whose properties are this register's fields (``PIR1bits.SSPIF``)."""
    #: name -> (position, field mask, mask of the other bits, that mask & the readable bits),
    #: for the setter.
    layout: dict[str, tuple[int, int, int, int]] = {}
    ns: dict[str, Any] = {"__slots__": ()}
    write = register.write
    rmask = register._rmask
    chk, umask, ureset = register._chk, register._umask, register._ureset
    keep, wmask, rcmask = register._keep, register._wmask, register._rcmask
    plain = register._plain  # (INTCON, PIR1, SSPCON1...): the merged value is the value
    for f in register.fields.values():
        pos, fmask, mask = f.pos, (1 << f.width) - 1, f.mask

        # ``register.read()`` inlined (the hot path of every ISR): a read hook, if attached
        # later by a peripheral, is still honoured on every access.
        def getter(_self: object, _p: int = pos, _m: int = fmask) -> int:
            h = register.read_hook
            return ((register.raw & rmask if h is None else h()) >> _p) & _m

        ns[f.name] = property(getter)
        others = REG_MASK & ~mask
        layout[f.name] = (pos, fmask, others, others & rmask)

    def __setattr__(_self: object, name: str, v: int) -> None:
        # One call per bit write (BSF/BCF): read-modify-write through the register's hooks.
        f = layout.get(name)
        if f is None:
            register._file.violation(f"{register.name}: no bit field {name!r}")
            return
        p, m, k, rk = f
        if not 0 <= v <= m:
            raise ValueError(f"{register.name}.{name}: {v!r} does not fit the field")
        h = register.read_hook
        if h is None:
            old = register.raw
            value = (old & rk) | (v << p)
        else:
            value = (h() & k) | (v << p)
            old = register.raw  # after the hook, which may change it
        if value & chk or (value & umask) != ureset:
            write(value)  # refused or unmodelled bits: the full path reports them
            return
        # Register.write's common case, inlined (one call less per BSF/BCF)
        new = value if plain else (old & keep) | (value & wmask) | (old & value & rcmask)
        register.raw = new
        hook = register.write_hook
        if hook is not None and (register.hook_always or (old ^ new) & register.hook_changed
                                 or new & ~old & register.hook_rising):
            hook(old, new)

    def __getattr__(_self: object, name: str) -> int:
        register._file.violation(f"{register.name}: no bit field {name!r}")
        return 0

    ns["__setattr__"] = __setattr__
    ns["__getattr__"] = __getattr__
    return type(f"{register.name}bits", (), ns)()


class SfrFile:
    """All registers of one device, by name and address, plus the firmware-facing view."""

    def __init__(self, specs: Iterable[RegisterSpec], *, mode: Mode = "strict") -> None:
        if mode not in ("strict", "warn"):
            raise ValueError(f"mode: {mode!r} must be 'strict' or 'warn'")
        self.mode: Mode = mode
        self.violations = 0
        self._by_name: dict[str, Register] = {}
        self._by_addr: dict[int, Register] = {}
        for spec in specs:
            r = Register(spec, self)
            if spec.name in self._by_name or spec.address in self._by_addr:
                raise ValueError(f"{spec.name}: duplicate register name or address")
            self._by_name[spec.name] = r
            self._by_addr[spec.address] = r
        self.view: Any = _make_view(self)

    def violation(self, message: str) -> None:
        """An access the model does not implement: raise (strict) or log and count (warn)."""
        self.violations += 1
        if self.mode == "strict":
            raise UnimplementedPeripheral(message)
        _log.warning("unimplemented: %s", message)

    # -- lookup ---------------------------------------------------------------------------------
    def __getitem__(self, name: str) -> Register:
        r = self._by_name.get(name)
        if r is None:
            raise UnimplementedPeripheral(f"SFR {name!r} is not implemented")
        return r

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def __iter__(self):  # type: ignore[no-untyped-def]
        return iter(self._by_name.values())

    def at(self, address: int) -> Register:
        r = self._by_addr.get(address)
        if r is None:
            raise UnimplementedPeripheral(f"SFR at 0x{address:03X} is not implemented")
        return r

    # -- firmware-style access by name or address (hooks fire) ----------------------------------
    def read(self, name: str) -> int:
        return self[name].read()

    def write(self, name: str, v: int) -> None:
        self[name].write(v)

    # -- peripheral access (raw, no hooks) ------------------------------------------------------
    def bit(self, name: str, field: str) -> int:
        r = self[name]
        f = r.field(field)
        return (r.raw >> f.pos) & ((1 << f.width) - 1)

    field = bit

    def set_field(self, name: str, field: str, v: int) -> None:
        r = self[name]
        f = r.field(field)
        if not 0 <= v < (1 << f.width):
            raise ValueError(f"{name}.{field}: {v!r} does not fit the field")
        r.raw = (r.raw & ~f.mask & REG_MASK) | (v << f.pos)

    def set_bit(self, name: str, field: str) -> None:
        r = self[name]
        r.raw |= r.field(field).mask

    def clear_bit(self, name: str, field: str) -> None:
        r = self[name]
        r.raw &= ~r.field(field).mask & REG_MASK

    def mask(self, name: str, field: str) -> int:
        """The in-register mask of a field, for peripherals that cache it."""
        return self[name].field(field).mask

    def hook(self, name: str, *, read: ReadHook | None = None,
             write: WriteHook | None = None, changed: int | None = None,
             rising: int | None = None) -> Register:
        """Attach hooks; ``changed``/``rising`` filter the write hook (``add_write_hook``)."""
        r = self[name]
        if read is not None:
            if r.read_hook is not None:
                raise ValueError(f"{name}: a read hook is already attached")
            r.read_hook = read
        if write is not None:
            r.add_write_hook(write, changed=changed, rising=rising)
        elif changed is not None or rising is not None:
            raise ValueError(f"{name}: changed/rising filter a write hook; none given")
        return r

    def reset(self) -> None:
        """Power-on values everywhere; hooks do not fire (peripherals reset themselves)."""
        for r in self._by_name.values():
            r.reset()


def _make_view(file: SfrFile) -> Any:
    """Firmware-facing object: register names are properties; ``<NAME>bits`` the bit views."""
    writers: dict[str, Callable[[int], None]] = {}
    ns: dict[str, Any] = {"__slots__": ()}
    for r in file:
        ns[r.name] = property(r.view_get)
        ns[r.name + "bits"] = r.bits
        writers[r.name] = r.write

    def __setattr__(_self: object, name: str, v: int) -> None:
        w = writers.get(name)
        if w is None:
            file.violation(f"SFR {name!r} is not implemented")
            return
        w(v)

    def __getattr__(_self: object, name: str) -> Any:
        file.violation(f"SFR {name!r} is not implemented")
        return 0

    ns["__setattr__"] = __setattr__
    ns["__getattr__"] = __getattr__
    return type("SfrView", (), ns)()


# ---------------------------------------------------------------------------------------------
# PIC18F452 register map (DS39564, table 4-2 addresses, table 4-3 power-on reset values;
# "x" reset bits are stored as 0).
# ---------------------------------------------------------------------------------------------
def _intr_bits(suffix: str) -> tuple[Field, ...]:
    names = ("TMR1", "TMR2", "CCP1", "SSP", "TX", "RC", "AD", "PSP")
    return tuple(flag(f"{n}{suffix}", i) for i, n in enumerate(names))


def _intr2_bits(suffix: str) -> tuple[Field, ...]:
    names = ("CCP2", "TMR3", "LVD", "BCL", "EE")
    return tuple(flag(f"{n}{suffix}", i) for i, n in enumerate(names))


def pic18f452_registers() -> tuple[RegisterSpec, ...]:
    """The SFRs this model implements (timers, CCP, ADC, MSSP, interrupts, ports A-D)."""
    return (
        reg("INTCON", 0xFF2, 0x00,
            flag("GIE", 7), flag("GIEH", 7), flag("PEIE", 6), flag("GIEL", 6),
            flag("TMR0IE", 5), flag("T0IE", 5), flag("INT0IE", 4), flag("RBIE", 3),
            flag("TMR0IF", 2), flag("T0IF", 2), flag("INT0IF", 1), flag("RBIF", 0)),
        reg("INTCON2", 0xFF1, 0xF5,
            flag("RBPU", 7, modelled=False), flag("INTEDG0", 6, modelled=False),
            flag("INTEDG1", 5, modelled=False), flag("INTEDG2", 4, modelled=False),
            flag("TMR0IP", 2), flag("T0IP", 2), flag("RBIP", 0)),
        reg("INTCON3", 0xFF0, 0xC0,
            flag("INT2IP", 7), flag("INT1IP", 6), flag("INT2IE", 4), flag("INT1IE", 3),
            flag("INT2IF", 1), flag("INT1IF", 0)),
        reg("RCON", 0xFD0, 0x1C,
            flag("IPEN", 7), flag("RI", 4), flag("TO", 3, "r"), flag("PD", 2, "r"),
            flag("POR", 1), flag("BOR", 0)),
        reg("PIR1", 0xF9E, 0x00, *_intr_bits("IF")),
        reg("PIE1", 0xF9D, 0x00, *_intr_bits("IE")),
        reg("IPR1", 0xF9F, 0xFF, *_intr_bits("IP")),
        reg("PIR2", 0xFA1, 0x00, *_intr2_bits("IF")),
        reg("PIE2", 0xFA0, 0x00, *_intr2_bits("IE")),
        reg("IPR2", 0xFA2, 0x1F, *_intr2_bits("IP")),
        # Timer0
        reg("T0CON", 0xFD5, 0xFF,
            flag("TMR0ON", 7), flag("T08BIT", 6), flag("T0CS", 5), flag("T0SE", 4),
            flag("PSA", 3), value("T0PS", 0, 3)),
        data("TMR0L", 0xFD6), data("TMR0H", 0xFD7),
        # Timer1 / Timer3
        reg("T1CON", 0xFCD, 0x00,
            flag("RD16", 7), value("T1CKPS", 4, 2), flag("T1OSCEN", 3, modelled=False),
            flag("T1SYNC", 2), flag("TMR1CS", 1), flag("TMR1ON", 0)),
        data("TMR1L", 0xFCE), data("TMR1H", 0xFCF),
        reg("T3CON", 0xFB1, 0x00,
            flag("RD16", 7), flag("T3CCP2", 6), value("T3CKPS", 4, 2), flag("T3CCP1", 3),
            flag("T3SYNC", 2), flag("TMR3CS", 1), flag("TMR3ON", 0)),
        data("TMR3L", 0xFB2), data("TMR3H", 0xFB3),
        # Timer2
        reg("T2CON", 0xFCA, 0x00,
            value("TOUTPS", 3, 4), flag("TMR2ON", 2), value("T2CKPS", 0, 2)),
        data("TMR2", 0xFCC), data("PR2", 0xFCB, 0xFF),
        # CCP1 / CCP2
        data("CCPR1L", 0xFBE), data("CCPR1H", 0xFBF),
        reg("CCP1CON", 0xFBD, 0x00, value("DC1B", 4, 2), value("CCP1M", 0, 4)),
        data("CCPR2L", 0xFBB), data("CCPR2H", 0xFBC),
        reg("CCP2CON", 0xFBA, 0x00, value("DC2B", 4, 2), value("CCP2M", 0, 4)),
        # ADC
        data("ADRESH", 0xFC4), data("ADRESL", 0xFC3),
        reg("ADCON0", 0xFC2, 0x00,
            value("ADCS", 6, 2), value("CHS", 3, 3), flag("GO", 2), flag("DONE", 2),
            flag("GO_DONE", 2), flag("ADON", 0)),
        reg("ADCON1", 0xFC1, 0x00, flag("ADFM", 7), flag("ADCS2", 6), value("PCFG", 0, 4)),
        # MSSP (behaviour lives in emulator/pic18/mssp.py)
        data("SSPBUF", 0xFC9), data("SSPADD", 0xFC8),
        reg("SSPSTAT", 0xFC7, 0x00,
            flag("SMP", 7), flag("CKE", 6), flag("D_A", 5, "r"), flag("P", 4, "r"),
            flag("S", 3, "r"), flag("R_W", 2, "r"), flag("UA", 1, "r"), flag("BF", 0, "r")),
        reg("SSPCON1", 0xFC6, 0x00,
            flag("WCOL", 7), flag("SSPOV", 6), flag("SSPEN", 5), flag("CKP", 4),
            value("SSPM", 0, 4)),
        reg("SSPCON2", 0xFC5, 0x00,
            flag("GCEN", 7), flag("ACKSTAT", 6, "r"), flag("ACKDT", 5), flag("ACKEN", 4),
            flag("RCEN", 3), flag("PEN", 2), flag("RSEN", 1), flag("SEN", 0)),
        # Ports (RA7 does not exist)
        reg("PORTA", 0xF80, 0x00, *port_bits("RA", 7)),
        reg("LATA", 0xF89, 0x00, *port_bits("LATA", 7)),
        reg("TRISA", 0xF92, 0x7F, *port_bits("TRISA", 7)),
        reg("PORTB", 0xF81, 0x00, *port_bits("RB")),
        reg("LATB", 0xF8A, 0x00, *port_bits("LATB")),
        reg("TRISB", 0xF93, 0xFF, *port_bits("TRISB")),
        reg("PORTC", 0xF82, 0x00, *port_bits("RC")),
        reg("LATC", 0xF8B, 0x00, *port_bits("LATC")),
        reg("TRISC", 0xF94, 0xFF, *port_bits("TRISC")),
        reg("PORTD", 0xF83, 0x00, *port_bits("RD")),
        reg("LATD", 0xF8C, 0x00, *port_bits("LATD")),
        reg("TRISD", 0xF95, 0xFF, *port_bits("TRISD")),
    )


def pic18f452_file(*, mode: Mode = "strict") -> SfrFile:
    """A fresh register file with the PIC18F452 map and no hooks (tests of one peripheral)."""
    return SfrFile(pic18f452_registers(), mode=mode)
