"""Turbo PMAC Ethernet protocol: the 8-byte request header and the reply framing. No sockets.

Request (host -> controller), big-endian:  RequestType (1) | Request (1) | wValue (2) |
wIndex (2) | wLength (2), then wLength payload bytes for "download" requests (0x40).
Replies with I3=2, I6=1 (what clients set at connect): ``data<CR>data<CR>...<ACK>``, a bare
``<ACK>`` for a command with no output, ``<BELL>ERRnnn<CR>`` for an error. A reply longer than
MAX_PACKET_BYTES is sent in pieces: the first answers the request, the rest GETBUFFER requests.
Source: shared/reference/pmac-ethernet.md (UMAC Turbo CPU manual, "Ethernet Protocol").
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum

HEADER = struct.Struct(">BBHHH")
HEADER_BYTES = HEADER.size  # 8
MAX_PACKET_BYTES = 1400  # the controller's largest reply packet
MAX_LINE_BYTES = 255  # the common client packs wLength of commands in one byte
ACK, CR, BELL, LF = b"\x06", b"\r", b"\x07", b"\n"
CTRL_K = 0x0B  # kill all motors


class RequestType(IntEnum):
    DOWNLOAD = 0x40  # host to controller, with payload
    UPLOAD = 0xC0  # controller to host


class Request(IntEnum):
    SENDLINE = 0xB0
    GETLINE = 0xB1
    FLUSH = 0xB3
    GETMEM = 0xB4
    SETMEM = 0xB5
    SETBIT = 0xBA
    SETBITS = 0xBB
    PORT = 0xBE
    GETRESPONSE = 0xBF
    READREADY = 0xC2
    CTRL_RESPONSE = 0xC4
    GETBUFFER = 0xC5
    WRITEBUFFER = 0xC6
    WRITEERROR = 0xC7
    FWDOWNLOAD = 0xCB
    IPADDRESS = 0xE0


class ProtocolError(ValueError):
    """Bytes that are not a PMAC request; ``offset`` is where in the stream it was found."""

    def __init__(self, message: str, offset: int) -> None:
        self.offset = offset
        super().__init__(f"{message} (at byte {offset})")


@dataclass(frozen=True)
class Packet:
    request_type: RequestType
    request: Request
    value: int
    index: int
    length: int
    payload: bytes = b""

    def encode(self) -> bytes:
        return (
            HEADER.pack(self.request_type, self.request, self.value, self.index, self.length)
            + self.payload
        )

    @property
    def text(self) -> str:
        """The payload as a command line (ASCII, NUL-terminated or not)."""
        return self.payload.split(b"\x00", 1)[0].decode("ascii", errors="replace")

    @property
    def control_character(self) -> int:
        """CTRL_RESPONSE carries its character in either byte of wValue (clients differ)."""
        return (self.value & 0xFF) or (self.value >> 8)


def command(text: str) -> Packet:
    """The GETRESPONSE request a client sends for a command line."""
    data = text.encode("ascii")
    return Packet(RequestType.DOWNLOAD, Request.GETRESPONSE, 0, 0, len(data), data)


class Decoder:
    """Incremental: feed bytes as they arrive, take complete packets out. Truncated frames wait
    for the rest; anything that is not a request raises ProtocolError (the server then replies
    with an error or closes that connection)."""

    def __init__(self, max_payload: int = MAX_PACKET_BYTES) -> None:
        self._buffer = bytearray()
        self._consumed = 0
        self.max_payload = max_payload

    def feed(self, data: bytes) -> list[Packet]:
        self._buffer += data
        packets = []
        while len(self._buffer) >= HEADER_BYTES:
            rtype, req, value, index, length = HEADER.unpack_from(self._buffer)
            try:
                rtype, req = RequestType(rtype), Request(req)
            except ValueError:
                bad = self._consumed
                self._buffer.clear()
                raise ProtocolError(
                    f"unknown request type 0x{rtype:02X} / request 0x{req:02X}", bad
                ) from None
            has_payload = rtype == RequestType.DOWNLOAD and req not in (
                Request.CTRL_RESPONSE,
                Request.FLUSH,
            )
            if has_payload and length > self.max_payload:
                bad = self._consumed
                self._buffer.clear()
                raise ProtocolError(f"payload of {length} bytes exceeds {self.max_payload}", bad)
            need = HEADER_BYTES + (length if has_payload else 0)
            if len(self._buffer) < need:
                break
            packets.append(
                Packet(rtype, req, value, index, length, bytes(self._buffer[HEADER_BYTES:need]))
            )
            del self._buffer[:need]
            self._consumed += need
        return packets

    @property
    def pending(self) -> int:
        return len(self._buffer)


def reply_lines(lines: list[str]) -> bytes:
    """A successful response: each line then CR, then ACK (a bare ACK when there are none)."""
    return b"".join(line.encode("ascii") + CR for line in lines) + ACK


def reply_error(code: int) -> bytes:
    """An error response with I6=1: BELL ERRnnn CR (no ACK)."""
    return BELL + f"ERR{code:03d}".encode() + CR


def split_packets(reply: bytes, size: int = MAX_PACKET_BYTES) -> list[bytes]:
    """The pieces of a long reply: the first answers GETRESPONSE, the rest GETBUFFER.

    The common client reads on while a piece is at least ``size`` bytes and does not end in CR
    or ACK, so a piece that would end in CR at ``size`` bytes takes one byte more.
    """
    pieces, start = [], 0
    while len(reply) - start > size:
        end = start + size
        while end < len(reply) and reply[end - 1 : end] in (CR, ACK):
            end += 1
        pieces.append(reply[start:end])
        start = end
    pieces.append(reply[start:])
    return pieces
