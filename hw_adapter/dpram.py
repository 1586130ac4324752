"""The dual-ported RAM a Turbo PMAC's Ethernet port reads and writes (requests 0xB4 GETMEM,
0xB5 SETMEM, 0xBA SETBIT, 0xBB SETBITS). No sockets here: a request in, its reply out.

The simulated controller has the 8k x 16-bit DPRAM option (16 KiB). Nothing in the simulator
writes it: it is a data-exchange area that clients fill and read back, as a PC and a motion
program would share it. The reference gives the request codes only; the argument conventions
below are our choice (*unverified*, see shared/reference/pmac-ethernet.md):

- GETMEM (upload): wValue = byte offset, wLength = bytes to read (at most 1400): those bytes.
- SETMEM (download): wValue = byte offset, the payload = bytes to write: ACK.
- SETBIT (download, no payload): wValue = byte offset of a 16-bit little-endian word, wIndex
  low byte = the bit number (0..15), high byte = 1 to set it, 0 to clear it: ACK.
- SETBITS (download): wValue = byte offset of a 16-bit word, payload = mask then value (two
  16-bit little-endian words): word = (word & ~mask) | (value & mask): ACK.

A request outside the DPRAM, or with arguments of the wrong size, gets ERR005 (as an illegal
parameter does on the command line) and changes nothing.
"""

from __future__ import annotations

import struct

from hw_adapter.commands import PmacErrorCode
from hw_adapter.protocol import ACK, MAX_PACKET_BYTES, Packet, Request, reply_error

DPRAM_BYTES = 16384  # 8k x 16-bit words
DPRAM_REQUESTS = frozenset({Request.GETMEM, Request.SETMEM, Request.SETBIT, Request.SETBITS})
_WORD = struct.Struct("<H")


class Dpram:
    def __init__(self, size: int = DPRAM_BYTES) -> None:
        self.memory = bytearray(size)

    def serve(self, packet: Packet) -> bytes:
        """The reply to one DPRAM request (see the module docstring)."""
        offset = packet.value
        if packet.request == Request.GETMEM:
            if packet.length > MAX_PACKET_BYTES or not self._inside(offset, packet.length):
                return _illegal()
            return bytes(self.memory[offset : offset + packet.length])
        if packet.request == Request.SETMEM:
            if not self._inside(offset, len(packet.payload)):
                return _illegal()
            self.memory[offset : offset + len(packet.payload)] = packet.payload
            return ACK
        if not self._inside(offset, _WORD.size):
            return _illegal()
        (word,) = _WORD.unpack_from(self.memory, offset)
        if packet.request == Request.SETBIT:
            bit, on = packet.index & 0xFF, packet.index >> 8
            if bit > 15 or on > 1:
                return _illegal()
            word = word | (1 << bit) if on else word & ~(1 << bit)
        else:  # SETBITS
            if len(packet.payload) != 2 * _WORD.size:
                return _illegal()
            mask, value = struct.unpack("<HH", packet.payload)
            word = (word & ~mask) | (value & mask)
        _WORD.pack_into(self.memory, offset, word)
        return ACK

    def _inside(self, offset: int, length: int) -> bool:
        return offset >= 0 and offset + length <= len(self.memory)


def _illegal() -> bytes:
    return reply_error(int(PmacErrorCode.ILLEGAL_PARAMETER))
