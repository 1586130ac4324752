"""The simulated Turbo PMAC on TCP: asyncio, one modal session per connection. No parsing here
beyond the codec; no physics here beyond asking the servo core to advance.

Requests served (shared/reference/pmac-ethernet.md): GETRESPONSE (a line, its whole response,
the rest of a long one by GETBUFFER), SENDLINE (a line; one byte back, its response waits for
GETLINE, a line at a time, or GETBUFFER), WRITEBUFFER (NUL-separated lines), READREADY, FLUSH,
CTRL_RESPONSE (Ctrl-K kills all), IPADDRESS, and the DPRAM's GETMEM, SETMEM, SETBIT and SETBITS
(hw_adapter.dpram); anything else gets ERR003.
Each reply leaves in one write with TCP_NODELAY (the common client reads once). Garbage or an
over-long line gets an error reply and that connection is closed; the server keeps serving.
Side channel (a second port, plain text, one line per request, never part of the PMAC protocol):
``ADVANCE <cycles>`` -> ``OK <cycle count>`` (lock-step mode only: simulated time advances only
when asked), ``TIME`` -> ``<cycle count>``, and fault injection for tests and scenarios:
``FAULT AMP <motor>``, ``FAULT GLITCH <motor> <counts>``, ``FAULT FOLLOWING <motor>``,
``FAULT SLOW <ms>`` (every later reply waits that long), ``FAULT DROP`` (closes every client
connection) -> ``OK``. Real-time mode: a task advances the servo core on the wall clock and
counts overruns; by default it spins between cycles (see ``run_realtime``).
"""

from __future__ import annotations

import asyncio
import logging
import socket
import time
from collections import deque
from typing import cast

from hw_adapter.commands import PmacCommandError, PmacErrorCode, Session, execute
from hw_adapter.dpram import DPRAM_REQUESTS, Dpram
from hw_adapter.protocol import (
    ACK,
    CR,
    Decoder,
    Packet,
    ProtocolError,
    Request,
    reply_error,
    reply_lines,
    split_packets,
)
from hw_adapter.servo import ServoCore

log = logging.getLogger("wdpr.pmac")
DEFAULT_PORT = 1025
FLUSH_REPLY = b"\x40"
SENDLINE_REPLY = b"\x40"  # one byte, as FLUSH's (its value: our choice, unverified)
RECEIVE_BYTES = 4096
SLOW = "slow reply"  # a hold on reading while FAULT SLOW delays a reply


def _next_line(pending: list[bytes]) -> bytes:
    """GETLINE: the next line of the pending response through its CR, or its terminator (ACK,
    or an error reply, which ends in CR too); a bare ACK when nothing is pending."""
    data = b"".join(pending)
    if not data:
        return ACK
    end = data.find(CR)
    line = data[:1] if data[:1] == ACK else data if end < 0 else data[: end + 1]
    rest = data[len(line) :]
    pending[:] = split_packets(rest) if rest else []
    return line


class PmacServer:
    def __init__(
        self,
        core: ServoCore,
        host: str = "127.0.0.1",
        port: int = DEFAULT_PORT,
        lockstep_port: int | None = None,
    ) -> None:
        self.core, self.host, self.port, self.lockstep_port = core, host, port, lockstep_port
        self.overruns = 0
        self.lockstep = lockstep_port is not None
        self.reply_delay_s = 0.0
        self.dpram = Dpram()
        self._connections: set[asyncio.Transport] = set()
        self._servers: list[asyncio.base_events.Server] = []

    async def start(self, side_port: int | None = None) -> None:
        """Listen; the side channel on ``lockstep_port`` (lock-step) or ``side_port`` (faults only)."""
        loop = asyncio.get_running_loop()
        self._servers.append(
            await loop.create_server(lambda: _PmacConnection(self), self.host, self.port)
        )
        port = self.lockstep_port if self.lockstep else side_port
        if port is not None:
            self._servers.append(
                await loop.create_server(lambda: _SideConnection(self), self.host, port)
            )
            self.side_port = self._servers[1].sockets[0].getsockname()[1]
            if self.lockstep:
                self.lockstep_port = self.side_port
        self.port = self._servers[0].sockets[0].getsockname()[1]

    async def close(self) -> None:
        for s in self._servers:
            s.close()
            await s.wait_closed()

    async def run_realtime(self, spin: bool = True) -> None:
        """Advance the servo core with the wall clock; a cycle that starts over one period late
        is an overrun. ``spin``: between cycles, poll the sockets without blocking, so each cycle
        starts on time and requests are served at once (one core stays busy, as a controller's
        servo processor is). Otherwise sleep until the cycle is due; that needs an event loop with
        fine timers (``pmac-sim`` runs on select(), whose timeout is in microseconds; with
        epoll's milliseconds the cycles come in bunches), and every wake-up costs its own
        latency (about 60 us on our VM)."""
        period = self.core.servo_period_s
        start = time.perf_counter()
        while True:
            due = start + (self.core.cycles + 1) * period
            delay = due - time.perf_counter()
            if delay > 0:
                await asyncio.sleep(0 if spin else delay)
                continue
            if delay < -period:
                self.overruns += 1
            self.core.advance(1)

    def handle(self, packet: Packet, session: Session, pending: list[bytes]) -> bytes:
        """The reply to one request (pure: used by the server and by the tests). ``pending``:
        what is left of the last response, for GETBUFFER, GETLINE and READREADY."""
        if packet.request == Request.GETRESPONSE:
            pieces = split_packets(self._response(packet.text, session))
            pending[:] = pieces[1:]
            return pieces[0]
        if packet.request == Request.SENDLINE:  # the response waits for GETLINE or GETBUFFER
            pending[:] = split_packets(self._response(packet.text, session))
            return SENDLINE_REPLY
        if packet.request == Request.GETLINE:
            return _next_line(pending)
        if packet.request == Request.WRITEBUFFER:
            return self._write_buffer(packet.payload, session)
        if packet.request in DPRAM_REQUESTS:
            return self.dpram.serve(packet)
        if packet.request == Request.GETBUFFER:
            return pending.pop(0) if pending else ACK
        if packet.request == Request.FLUSH:
            pending.clear()
            return FLUSH_REPLY
        if packet.request == Request.READREADY:
            return bytes([1 if pending else 0, 0])
        if packet.request == Request.CTRL_RESPONSE:
            if packet.control_character == 0x0B:
                self.core.kill_all()
            return ACK
        if packet.request == Request.IPADDRESS:
            return socket.inet_aton(self.host if self.host != "0.0.0.0" else "127.0.0.1")
        return reply_error(int(PmacErrorCode.UNRECOGNISED_COMMAND))

    def _response(self, line: str, session: Session) -> bytes:
        """The whole response to one command line: its lines then ACK, or its error."""
        try:
            return reply_lines(execute(line, session, self.core))
        except PmacCommandError as exc:
            log.info("command %r -> %s", line, exc)
            return reply_error(int(exc.code))

    def _write_buffer(self, payload: bytes, session: Session) -> bytes:
        """WRITEBUFFER: NUL-separated lines, run in order, their output dropped (a download of
        lines has none to give). The first error stops it; the 4-byte reply then holds the line
        number (from 1, little-endian) in bytes 0-1, the error number in byte 2 and 0x80 in
        byte 3; all zero when every line ran. (Byte order and counting: our choice, unverified.)"""
        lines = payload.split(b"\x00")
        if lines and lines[-1] == b"":
            lines.pop()
        for number, raw in enumerate(lines, start=1):
            line = raw.decode("ascii", errors="replace")
            try:
                execute(line, session, self.core)
            except PmacCommandError as exc:
                log.info("buffer line %d %r -> %s", number, line, exc)
                return bytes([number & 0xFF, (number >> 8) & 0xFF, int(exc.code), 0x80])
        return bytes(4)

    def side_request(self, words: list[str]) -> str:
        """One side-channel request (pure apart from its effect)."""
        upper = [w.upper() for w in words]
        if len(upper) == 2 and upper[0] == "ADVANCE" and upper[1].isdigit():
            if not self.lockstep:
                return "ERR ADVANCE needs lock-step mode (the servo loop runs on the wall clock)"
            self.core.advance(int(upper[1]))
            return f"OK {self.core.cycles}"
        if upper == ["TIME"]:
            return str(self.core.cycles)
        if len(upper) >= 2 and upper[0] == "FAULT":
            kind, args = upper[1], upper[2:]
            try:
                if kind == "AMP" and len(args) == 1:
                    self.core.inject_amplifier_fault(int(args[0]))
                elif kind == "GLITCH" and len(args) == 2:
                    self.core.inject_encoder_glitch(int(args[0]), int(args[1]))
                elif kind == "FOLLOWING" and len(args) == 1:
                    self.core.inject_following_error(int(args[0]))
                elif kind == "SLOW" and len(args) == 1:
                    self.reply_delay_s = float(args[0]) / 1e3
                elif kind == "DROP" and not args:
                    for transport in list(self._connections):
                        transport.close()
                else:
                    return f"ERR unknown fault {' '.join(words[1:])!r}"
            except (ValueError, IndexError) as exc:
                return f"ERR {exc}"
            log.warning("fault injected: %s", " ".join(words[1:]))
            return "OK"
        return "ERR expected ADVANCE <cycles>, TIME or FAULT <kind> ..."


class _Receiving(asyncio.BufferedProtocol):
    """Reads into one preallocated buffer. (A plain Protocol or StreamReader makes the transport
    allocate a 256 KiB bytes object per read; on our VM that alone cost 80 us a round trip.)"""

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        # a TCP server's transport: a Transport (the base class the protocol API declares says less)
        self.transport = cast("asyncio.Transport", transport)
        self._buffer = memoryview(bytearray(RECEIVE_BYTES))
        self._holds: set[str] = set()  # why reading is paused; it resumes when none is left

    def get_buffer(self, sizehint: int) -> memoryview:
        return self._buffer

    def buffer_updated(self, nbytes: int) -> None:
        self.received(bytes(self._buffer[:nbytes]))

    def received(self, data: bytes) -> None:
        raise NotImplementedError

    def hold(self, reason: str) -> None:
        if not self._holds:
            self.transport.pause_reading()
        self._holds.add(reason)

    def release(self, reason: str) -> None:
        self._holds.discard(reason)
        if not self._holds and not self.transport.is_closing():
            self.transport.resume_reading()

    # back-pressure: a client that stops reading its replies stops being read
    def pause_writing(self) -> None:
        self.hold("writing")

    def resume_writing(self) -> None:
        self.release("writing")


class _PmacConnection(_Receiving):
    """One PMAC client: its decoder, modal session and pending GETBUFFER pieces. Replies leave in
    request order, each in one write; with FAULT SLOW each waits, and reading pauses meanwhile."""

    def __init__(self, server: PmacServer) -> None:
        self.server = server
        self.decoder, self.session = Decoder(), Session()
        self.pending: list[bytes] = []
        self._queue: deque = deque()

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        super().connection_made(transport)
        sock = transport.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.peer = transport.get_extra_info("peername")
        self.server._connections.add(self.transport)

    def connection_lost(self, exc: Exception | None) -> None:
        self.server._connections.discard(self.transport)

    def received(self, data: bytes) -> None:
        try:
            self._queue.extend(self.decoder.feed(data))
        except ProtocolError as exc:
            log.warning("%s: %s; closing", self.peer, exc)
            self._queue.clear()
            self.transport.write(reply_error(int(PmacErrorCode.UNRECOGNISED_COMMAND)))
            self.transport.close()
            return
        self._serve()

    def _serve(self) -> None:
        while self._queue and SLOW not in self._holds and not self.transport.is_closing():
            packet = self._queue.popleft()
            if log.isEnabledFor(logging.DEBUG):
                log.debug("%s: %s %r", self.peer, packet.request.name, packet.text)
            reply = self.server.handle(packet, self.session, self.pending)
            delay = self.server.reply_delay_s
            if delay:
                self.hold(SLOW)
                asyncio.get_running_loop().call_later(delay, self._reply_late, reply)
                return
            self.transport.write(reply)

    def _reply_late(self, reply: bytes) -> None:
        if self.transport.is_closing():
            return
        self.transport.write(reply)
        self.release(SLOW)
        self._serve()


class _SideConnection(_Receiving):
    """The side channel: one plain-text request per line, one reply line each. A line longer
    than RECEIVE_BYTES gets one error reply and is skipped up to its end."""

    def __init__(self, server: PmacServer) -> None:
        self.server = server
        self._partial = b""
        self._skipping = False

    def received(self, data: bytes) -> None:
        lines = (self._partial + data).split(b"\n")
        self._partial = lines.pop()
        if self._skipping and lines:
            lines.pop(0)  # the end of the over-long line
            self._skipping = False
        replies = [
            self.server.side_request(line.decode(errors="replace").split()) for line in lines
        ]
        if len(self._partial) > RECEIVE_BYTES:
            self._partial = b""
            if not self._skipping:
                replies.append(f"ERR line longer than {RECEIVE_BYTES} bytes")
            self._skipping = True
        if replies:
            self.transport.write("".join(r + "\n" for r in replies).encode())
