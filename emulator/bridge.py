"""``wmr-rig bridge-emulator``: a Bus Pirate on a pseudo-terminal with the two servo slaves.

Why: ``wmr-rig run --bus buspirate:/dev/pts/N`` then drives the real serial path -- pyserial,
the tty layer, the Bus Pirate's binary protocol -- with nothing but software. The bridge prints
the pty's path (``/dev/pts/N``) on stdout, answers the serial bytes with
:class:`protocol.buspirate.BusPirateDevice` over :class:`emulator.bridge_ops.SlaveBusOps`, and
serves its control socket (``emulator/bridge_link.py``) for virtual time and the plant coupling.
Everything runs in one thread in arrival order; the control requests are request/reply, so a
transaction's announced start cycle always arrives before its serial bytes.

``--no-slaves`` leaves the bus empty: every address is NACKed (a fault test). SIGINT/SIGTERM
end the bridge cleanly (exit 0): the advertisement and socket are removed, the pty closed.

:func:`bench_realtime` measures ``run --realtime`` against a bridge (deadline misses, jitter).
"""

from __future__ import annotations

import argparse
import json
import os
import selectors
import signal
import socket
import sys
import termios
import tty
from pathlib import Path
from types import FrameType
from typing import Any

from emulator.bridge_link import (
    BRIDGE_TARGET,
    OP_NEXT,
    OP_RESET,
    OP_STRETCH,
    advert_dir,
    advert_path,
    decode_next,
    decode_request,
)
from emulator.bridge_ops import SlaveBusOps
from emulator.errors import RigError
from emulator.lockstep.channel import ChannelClosed, FrameChannel
from emulator.lockstep.node import one_line
from emulator.lockstep.wire import ErrorCode, Kind, encode_error, encode_stretch
from emulator.rig import messages as msg
from protocol.buspirate import BusPirateDevice

READ_CHUNK = 4096
SLAVE_NAMES = {"slave_r": "right", "slave_l": "left"}


class _Stop(Exception):
    """SIGINT/SIGTERM: leave the loop and clean up."""


def open_pty() -> tuple[int, int, str]:
    """(master fd, slave fd, slave path), the slave side in raw mode.

    The bridge keeps the slave fd open for its lifetime so the master side never reads EIO
    between two clients (a run's probe closes the port, the master then reopens it).
    """
    master, slave = os.openpty()
    tty.setraw(slave, termios.TCSANOW)
    attrs = termios.tcgetattr(slave)
    attrs[3] &= ~termios.ECHO
    termios.tcsetattr(slave, termios.TCSANOW, attrs)
    os.set_blocking(master, False)
    return master, slave, os.ttyname(slave)


class Bridge:
    """The emulated Bus Pirate, its slaves and its control socket (see the module docstring)."""

    def __init__(self, cfg: Any, *, slaves: bool = True) -> None:
        self.with_slaves = slaves
        self.device: BusPirateDevice | None = None
        self._build(cfg)
        self.device = BusPirateDevice(self.ops, strict=False)
        self.master_fd, self.slave_fd, self.pty = open_pty()
        advert_dir().mkdir(mode=0o700, parents=True, exist_ok=True)
        self.advert = advert_path(self.pty)
        self.sock_path = str(self.advert.with_suffix(".sock"))
        if os.path.exists(self.sock_path):
            os.unlink(self.sock_path)  # a stale socket of a bridge that died on this pty
        self.listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.listener.bind(self.sock_path)
        self.listener.listen(4)
        tmp = self.advert.with_suffix(".tmp")
        tmp.write_text(json.dumps({"socket": self.sock_path, "pid": os.getpid(), "pty": self.pty}))
        os.replace(tmp, self.advert)
        self.sel = selectors.DefaultSelector()
        self.sel.register(self.master_fd, selectors.EVENT_READ, "pty")
        self.sel.register(self.listener, selectors.EVENT_READ, "listen")
        self.clients: dict[int, FrameChannel] = {}

    def _build(self, cfg: Any) -> None:
        """Fresh slaves at cycle 0 (power-on), and a bus cursor at 0."""
        from emulator.rig.slave_node import SlaveNode

        self.cfg = cfg
        self.nodes = (
            {name: SlaveNode(cfg, role) for name, role in SLAVE_NAMES.items()}
            if self.with_slaves
            else {}
        )
        self.ops = SlaveBusOps(
            list(self.nodes.values()), fosc_hz=cfg.mcu.fosc_hz, bus_hz=self._bus_hz
        )
        if self.device is not None:
            self.device.ops = self.ops

    def _bus_hz(self) -> int:
        return self.device.bus_hz if self.device is not None else self.cfg.bus.hz

    # -- serial ------------------------------------------------------------------------------
    def _serial(self) -> None:
        try:
            data = os.read(self.master_fd, READ_CHUNK)
        except BlockingIOError:
            return
        except OSError:  # EIO: no slave side open (cannot happen while we hold it)
            return
        assert self.device is not None
        reply = self.device.feed(data)
        view = memoryview(reply)
        while view:
            try:
                n = os.write(self.master_fd, view)
            except BlockingIOError:
                self.sel.select(0.001)
                continue
            view = view[n:]

    # -- control -----------------------------------------------------------------------------
    def _serve(self, target: str, request: bytes) -> bytes:
        if target == BRIDGE_TARGET:
            if request[:1] == OP_NEXT:
                self.ops.announce(decode_next(request))
                return b""
            if request[:1] == OP_STRETCH:
                return encode_stretch(self.ops.take_stretch())
            if request[:1] == OP_RESET:
                from emulator.config import parse_config

                self._build(parse_config(request[1:].decode(), source="run config"))
                return b""
            raise RigError(f"bridge: unknown request {request[:1]!r}")
        if target not in SLAVE_NAMES:
            raise RigError(f"bridge: unknown target {target!r}")
        node = self.nodes.get(target)
        if node is not None:
            return node.handle(request)
        op = request[:1]  # --no-slaves: an empty bus still answers the rig's coupling
        if op == msg.OP_ADVANCE:
            return msg.encode_slave_advance_reply(0, [])
        if op == msg.OP_STATS:
            return msg.encode_stats({})
        return b""

    def _control(self, ch: FrameChannel) -> None:
        try:
            ch.fill()
        except (ChannelClosed, OSError):
            self.sel.unregister(ch.sock)
            self.clients.pop(ch.fileno(), None)
            ch.close()
            return
        while (frame := ch.pending()) is not None:
            kind, payload = frame
            try:
                if kind is not Kind.PEER_REQUEST:
                    raise RigError(f"bridge: unexpected {kind.name} frame")
                target, request = decode_request(payload)
                reply = self._serve(target, request)
            except Exception as exc:
                err = encode_error(ErrorCode.HANDLER, "bridge", one_line(exc))
                ch.try_send(Kind.PEER_ERROR, err)
                continue
            ch.send(Kind.PEER_REPLY, reply)

    def serve_forever(self) -> None:
        while True:
            for key, _ in self.sel.select():
                if key.data == "pty":
                    self._serial()
                elif key.data == "listen":
                    conn, _ = self.listener.accept()
                    ch = FrameChannel(conn)
                    self.clients[conn.fileno()] = ch
                    self.sel.register(conn, selectors.EVENT_READ, ch)
                else:
                    self._control(key.data)

    def close(self) -> None:
        for path in (self.advert, Path(self.sock_path)):
            try:
                path.unlink()
            except OSError:
                pass
        for ch in self.clients.values():
            ch.close()
        self.listener.close()
        self.sel.close()
        for fd in (self.master_fd, self.slave_fd):
            try:
                os.close(fd)
            except OSError:
                pass


def main_bridge(args: argparse.Namespace) -> int:
    """CLI entry: build the bridge, print the pty path, serve until SIGINT/SIGTERM."""
    from emulator.config import load_config

    cfg = load_config(getattr(args, "config", None))
    bridge = Bridge(cfg, slaves=not getattr(args, "no_slaves", False))

    def handler(signum: int, frame: FrameType | None) -> None:
        raise _Stop

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        print(f"bridge-emulator: Bus Pirate on {bridge.pty}", flush=True)
        print(f"bridge-emulator: control socket {bridge.sock_path}", flush=True)
        bridge.serve_forever()
    except _Stop:
        pass
    finally:
        bridge.close()
        for s, h in old.items():
            signal.signal(s, h)
    sys.stdout.flush()
    return 0
