"""A length-prefixed frame stream over one end of a Unix-domain socket pair.

Reads are buffered (one ``recv`` usually brings a whole frame), writes are one ``sendall`` per
frame. Blocking sockets throughout: the conductor polls before it reads, so a read after a
readable poll never blocks, and a dead peer shows up as EOF.
"""

from __future__ import annotations

import socket

from emulator.lockstep.wire import FRAME_HEADER, Kind, decode_frame_header, encode_frame

RECV_CHUNK = 64 * 1024
_HDR = FRAME_HEADER.size


class ChannelClosed(EOFError):
    """The other end closed the socket (its process exited or dropped the channel)."""


class FrameChannel:
    """Frames in both directions over one socket."""

    __slots__ = ("sock", "_buf", "_rx", "closed")

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self._buf = bytearray()
        self._rx = memoryview(bytearray(RECV_CHUNK))  # reused: no allocation per recv
        self.closed = False

    def fileno(self) -> int:
        return self.sock.fileno()

    def send(self, kind: Kind, payload: bytes = b"") -> None:
        self.sock.sendall(encode_frame(kind, payload))

    def try_send(self, kind: Kind, payload: bytes = b"") -> bool:
        """Send without blocking or raising (shutdown paths); False if it did not go out whole."""
        frame = encode_frame(kind, payload)
        try:
            return self.sock.send(frame, socket.MSG_DONTWAIT) == len(frame)
        except OSError:
            return False

    def pending(self) -> tuple[Kind, bytes] | None:
        """A complete frame already buffered, taken off the buffer; else None."""
        buf = self._buf
        if len(buf) < _HDR:
            return None
        length, kind = decode_frame_header(buf)
        end = _HDR + length
        if len(buf) < end:
            return None
        payload = bytes(buf[_HDR:end])
        del buf[:end]
        return kind, payload

    def fill(self) -> None:
        """One ``recv`` into the buffer (call when poll says readable). Raises ChannelClosed."""
        n = self.sock.recv_into(self._rx)
        if not n:
            self.closed = True
            raise ChannelClosed("end of stream")
        self._buf += self._rx[:n]

    def recv(self) -> tuple[Kind, bytes]:
        """Block until a whole frame is here."""
        while True:
            frame = self.pending()
            if frame is not None:
                return frame
            self.fill()

    def close(self) -> None:
        self.closed = True
        try:
            self.sock.close()
        except OSError:
            pass
