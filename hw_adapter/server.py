"""The simulated Turbo PMAC on TCP: asyncio, one modal session per connection. No parsing here
beyond the codec; no physics here beyond asking the servo core to advance.

Each reply leaves in one write with TCP_NODELAY (the common client reads once). Garbage or an
over-long line gets an error reply and that connection is closed; the server keeps serving.
Lock-step mode: simulated time advances only when asked on the side channel (a second port,
plain text: ``ADVANCE <cycles>`` -> ``OK <cycle count>``, ``TIME`` -> ``<cycle count>``).
Real-time mode: a task advances the servo core on the wall clock and counts overruns.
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
        self._servers: list[asyncio.base_events.Server] = []

    async def start(self) -> None:
        self._servers.append(await asyncio.start_server(self._client, self.host, self.port))
        if self.lockstep_port is not None:
            self._servers.append(await asyncio.start_server(self._lockstep, self.host, self.lockstep_port))
        self.port = self._servers[0].sockets[0].getsockname()[1]
        if self.lockstep_port is not None:
            self.lockstep_port = self._servers[1].sockets[0].getsockname()[1]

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
                    writer.write(self.handle(packet, session, pending))
                await writer.drain()
        except (ConnectionError, asyncio.IncompleteReadError):
            pass
        finally:
            writer.close()

    async def _lockstep(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            while line := await reader.readline():
                words = line.decode(errors="replace").split()
                if len(words) == 2 and words[0].upper() == "ADVANCE" and words[1].isdigit():
                    self.core.advance(int(words[1]))
                    writer.write(f"OK {self.core.cycles}\n".encode())
                elif words == ["TIME"]:
                    writer.write(f"{self.core.cycles}\n".encode())
                else:
                    writer.write(b"ERR expected 'ADVANCE <cycles>' or 'TIME'\n")
                await writer.drain()
        finally:
            writer.close()
