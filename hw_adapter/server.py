"""The simulated Turbo PMAC on TCP: asyncio, one modal session per connection. No parsing here
beyond the codec; no physics here beyond asking the servo core to advance.

Each reply leaves in one write with TCP_NODELAY (the common client reads once). Garbage or an
over-long line gets an error reply and that connection is closed; the server keeps serving.
Side channel (a second port, plain text, one line per request, never part of the PMAC protocol):
``ADVANCE <cycles>`` -> ``OK <cycle count>`` (lock-step mode only: simulated time advances only
when asked), ``TIME`` -> ``<cycle count>``, and fault injection for tests and scenarios:
``FAULT AMP <motor>``, ``FAULT GLITCH <motor> <counts>``, ``FAULT FOLLOWING <motor>``,
``FAULT SLOW <ms>`` (every later reply waits that long), ``FAULT DROP`` (closes every client
connection) -> ``OK``. Real-time mode: a task advances the servo core on the wall clock and
counts overruns.
"""

from __future__ import annotations

import asyncio
import logging
import socket
import time

from .commands import PmacCommandError, PmacErrorCode, Session, execute
from .protocol import ACK, Decoder, ProtocolError, Request, reply_error, reply_lines, split_packets
from .servo import ServoCore

log = logging.getLogger("wdpr.pmac")
DEFAULT_PORT = 1025
FLUSH_REPLY = b"\x40"


class PmacServer:
    def __init__(self, core: ServoCore, host: str = "127.0.0.1", port: int = DEFAULT_PORT, lockstep_port: int | None = None):
        self.core, self.host, self.port, self.lockstep_port = core, host, port, lockstep_port
        self.overruns = 0
        self.lockstep = lockstep_port is not None
        self.reply_delay_s = 0.0
        self._writers: set[asyncio.StreamWriter] = set()
        self._servers: list[asyncio.base_events.Server] = []

    async def start(self, side_port: int | None = None) -> None:
        """Listen; the side channel on ``lockstep_port`` (lock-step) or ``side_port`` (faults only)."""
        self._servers.append(await asyncio.start_server(self._client, self.host, self.port))
        port = self.lockstep_port if self.lockstep else side_port
        if port is not None:
            self._servers.append(await asyncio.start_server(self._side, self.host, port))
            self.side_port = self._servers[1].sockets[0].getsockname()[1]
            if self.lockstep:
                self.lockstep_port = self.side_port
        self.port = self._servers[0].sockets[0].getsockname()[1]

    async def close(self) -> None:
        for s in self._servers:
            s.close()
            await s.wait_closed()

    async def run_realtime(self) -> None:
        """Advance the servo core with the wall clock; a cycle that starts late is an overrun."""
        period = self.core.servo_period_s
        start = time.perf_counter()
        while True:
            due = start + (self.core.cycles + 1) * period
            delay = due - time.perf_counter()
            if delay > 0:
                await asyncio.sleep(delay)
            elif delay < -period:
                self.overruns += 1
            self.core.advance(1)

    def handle(self, packet, session: Session, pending: list[bytes]) -> bytes:
        """The reply to one request (pure: used by the server and by the tests)."""
        if packet.request == Request.GETRESPONSE:
            try:
                reply = reply_lines(execute(packet.text, session, self.core))
            except PmacCommandError as exc:
                log.info("command %r -> %s", packet.text, exc)
                reply = reply_error(int(exc.code))
            pieces = split_packets(reply)
            pending[:] = pieces[1:]
            return pieces[0]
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

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        sock = writer.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        peer = writer.get_extra_info("peername")
        decoder, session, pending = Decoder(), Session(), []
        self._writers.add(writer)
        try:
            while data := await reader.read(4096):
                try:
                    packets = decoder.feed(data)
                except ProtocolError as exc:
                    log.warning("%s: %s; closing", peer, exc)
                    writer.write(reply_error(int(PmacErrorCode.UNRECOGNISED_COMMAND)))
                    await writer.drain()
                    break
                for packet in packets:
                    log.debug("%s: %s %r", peer, packet.request.name, packet.text)
                    reply = self.handle(packet, session, pending)
                    if self.reply_delay_s:
                        await asyncio.sleep(self.reply_delay_s)
                    writer.write(reply)
                await writer.drain()
        except (ConnectionError, asyncio.IncompleteReadError):
            pass
        finally:
            self._writers.discard(writer)
            writer.close()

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
                    for w in list(self._writers):
                        w.close()
                else:
                    return f"ERR unknown fault {' '.join(words[1:])!r}"
            except (ValueError, IndexError) as exc:
                return f"ERR {exc}"
            log.warning("fault injected: %s", " ".join(words[1:]))
            return "OK"
        return "ERR expected ADVANCE <cycles>, TIME or FAULT <kind> ..."

    async def _side(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            while line := await reader.readline():
                writer.write((self.side_request(line.decode(errors="replace").split()) + "\n").encode())
                await writer.drain()
        except ConnectionError:
            pass
        finally:
            writer.close()
