"""Every request code of the PMAC Ethernet reference and a GUI's status poll, sent over a raw
socket to the real TCP server (no client library in between)."""

from __future__ import annotations

import socket
import struct

import pytest

from hw_adapter.protocol import ACK, BELL, CR, HEADER, Request, RequestType
from tests.hw_adapter.test_server import server  # noqa: F401 (the fixture)

DOWNLOAD, UPLOAD = RequestType.DOWNLOAD, RequestType.UPLOAD


class Raw:
    """One connection that sends frames as bytes and reads each reply whole."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=5.0)

    def ask(
        self,
        rtype: int,
        request: int,
        value: int = 0,
        index: int = 0,
        data: bytes = b"",
        n: int = 0,
    ) -> bytes:
        length = n or len(data)
        self.sock.sendall(HEADER.pack(rtype, request, value, index, length) + data)
        return self.sock.recv(4096)

    def line(self, text: str) -> bytes:
        return self.ask(DOWNLOAD, Request.GETRESPONSE, data=text.encode())


@pytest.fixture
def raw(server):  # noqa: F811
    conn = Raw(server.port)
    assert conn.line("i6=1 i3=2") == ACK
    yield conn
    conn.sock.close()


def test_sendline_then_getline_returns_the_response_line_by_line(raw):
    assert raw.ask(DOWNLOAD, Request.SENDLINE, data=b"i10 i130 ver") == b"\x40"
    assert raw.ask(UPLOAD, Request.READREADY, n=2)[0] == 1  # the response waits
    lines = [raw.ask(UPLOAD, Request.GETLINE, n=1400) for _ in range(4)]
    assert lines[0] == b"3713707" + CR and lines[2] == b"1.947" + CR and lines[3] == ACK
    assert raw.ask(UPLOAD, Request.READREADY, n=2)[0] == 0
    assert raw.ask(UPLOAD, Request.GETLINE, n=1400) == ACK  # nothing pending: a bare ACK


def test_sendline_of_a_bad_line_leaves_its_error_for_getline_or_getbuffer(raw):
    assert raw.ask(DOWNLOAD, Request.SENDLINE, data=b"nonsense") == b"\x40"
    assert raw.ask(UPLOAD, Request.GETLINE, n=1400) == BELL + b"ERR003" + CR
    raw.ask(DOWNLOAD, Request.SENDLINE, data=b"p1..3")
    assert raw.ask(UPLOAD, Request.GETBUFFER, n=1400) == b"0\r0\r0\r" + ACK


def test_writebuffer_runs_every_line_and_names_the_line_that_failed(raw, server):  # noqa: F811
    assert raw.ask(DOWNLOAD, Request.WRITEBUFFER, data=b"p1=5\x00p2=7\x00") == bytes(4)
    assert raw.line("p1 p2") == b"5\r7\r" + ACK
    reply = raw.ask(DOWNLOAD, Request.WRITEBUFFER, data=b"p3=1\x00nonsense\x00p4=1\x00")
    assert reply == bytes([2, 0, 3, 0x80])  # line 2, ERR003
    assert raw.line("p3 p4") == b"1\r0\r" + ACK  # line 1 ran, line 3 did not


def test_dpram_reads_back_what_setmem_setbit_and_setbits_wrote(raw):
    assert raw.ask(UPLOAD, Request.GETMEM, value=100, n=4) == bytes(4)
    assert raw.ask(DOWNLOAD, Request.SETMEM, value=100, data=b"\x01\x02\x03\x04") == ACK
    assert raw.ask(UPLOAD, Request.GETMEM, value=100, n=4) == b"\x01\x02\x03\x04"
    assert raw.ask(DOWNLOAD, Request.SETBIT, value=200, index=0x0103) == ACK  # set bit 3
    assert raw.ask(DOWNLOAD, Request.SETBIT, value=200, index=0x0100) == ACK  # set bit 0
    assert raw.ask(DOWNLOAD, Request.SETBIT, value=200, index=0x0003) == ACK  # clear bit 3
    assert raw.ask(UPLOAD, Request.GETMEM, value=200, n=2) == b"\x01\x00"
    masked = struct.pack("<HH", 0xFF00, 0xABCD)
    assert raw.ask(DOWNLOAD, Request.SETBITS, value=200, data=masked) == ACK
    assert raw.ask(UPLOAD, Request.GETMEM, value=200, n=2) == struct.pack("<H", 0xAB01)


def test_dpram_requests_outside_it_are_refused_and_change_nothing(raw, server):  # noqa: F811
    before = bytes(server.dpram.memory)
    assert raw.ask(UPLOAD, Request.GETMEM, value=16383, n=2) == BELL + b"ERR005" + CR
    assert raw.ask(DOWNLOAD, Request.SETMEM, value=16383, data=b"ab") == BELL + b"ERR005" + CR
    assert raw.ask(DOWNLOAD, Request.SETBIT, value=0, index=0x0110) == BELL + b"ERR005" + CR
    assert raw.ask(DOWNLOAD, Request.SETBITS, value=0, data=b"\x01") == BELL + b"ERR005" + CR
    assert bytes(server.dpram.memory) == before
    assert raw.line("i10") == b"3713707" + CR + ACK  # and the connection goes on


def test_a_gui_status_poll_is_answered_whole(raw):
    reply = raw.line("i65???&1??%")
    assert reply.endswith(ACK) and len(reply[:-1].split(CR)) == 5  # 4 lines, then the empty tail
    _, global_status, cs_status, feedrate = reply[:-1].split(CR)[:4]
    assert len(global_status) == 12 and len(cs_status) == 18 and feedrate == b"100"
    per_motor = raw.line("#3?PVF m390 p99")
    status, p, v, f, m390, p99 = per_motor[:-1].split(CR)[:6]
    assert len(status) == 12 and all(float(x) == float(x) for x in (p, v, f, m390, p99))


def test_the_feed_rate_override_is_kept_per_coordinate_system(raw):
    assert raw.line("&2%50") == ACK
    assert raw.line("&2% &1%") == b"50\r100\r" + ACK
    assert raw.line("&2%-1") == BELL + b"ERR005" + CR
    assert raw.line("$$$ &2%") == b"100\r" + ACK  # a reset restores it


def test_ctrl_response_flush_readready_and_ipaddress_are_served(raw, server):  # noqa: F811
    raw.line("#1O10")
    assert server.core.motors[0].dac != 0
    assert raw.ask(DOWNLOAD, Request.CTRL_RESPONSE, value=0x0B) == ACK  # Ctrl-K kills all
    assert server.core.motors[0].dac == 0
    assert raw.ask(DOWNLOAD, Request.FLUSH) == b"\x40"
    assert raw.ask(UPLOAD, Request.READREADY, n=2) == b"\x00\x00"
    assert raw.ask(UPLOAD, Request.IPADDRESS, n=4) == socket.inet_aton("127.0.0.1")
