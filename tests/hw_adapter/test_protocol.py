import pytest

from hw_adapter.protocol import (
    ACK,
    BELL,
    CR,
    MAX_PACKET_BYTES,
    Decoder,
    Packet,
    ProtocolError,
    Request,
    RequestType,
    command,
    reply_error,
    reply_lines,
    split_packets,
)


def test_command_encodes_to_the_bytes_the_python_client_sends():
    # dls-pmaclib: 40 BF 00 00 00 00 00 <len> + command
    assert command("#1p").encode() == bytes.fromhex("40bf0000000000 03".replace(" ", "")) + b"#1p"


def test_getbuffer_request_golden_bytes():
    packet = Packet(RequestType.UPLOAD, Request.GETBUFFER, 0, 0, 0x0800)
    assert packet.encode() == bytes.fromhex("c0c5000000000800")


def test_decoder_waits_for_truncated_frames_and_splits_back_to_back_ones():
    d = Decoder()
    wire = command("ver").encode() + command("i20..23").encode()
    assert d.feed(wire[:5]) == []  # half a header
    assert [p.text for p in d.feed(wire[5:12])] == ["ver"]  # the first frame ends at byte 11
    assert d.pending == 1
    assert [p.text for p in d.feed(wire[12:])] == ["i20..23"]
    assert d.pending == 0


def test_decoder_reads_control_characters_from_either_byte_of_wvalue():
    d = Decoder()
    low = Packet(RequestType.DOWNLOAD, Request.CTRL_RESPONSE, 0x000B, 0, 0).encode()
    high = Packet(RequestType.DOWNLOAD, Request.CTRL_RESPONSE, 0x0B00, 0, 0).encode()
    assert [p.control_character for p in d.feed(low + high)] == [0x0B, 0x0B]


def test_decoder_refuses_garbage_and_oversized_payloads_with_the_offset():
    with pytest.raises(
        ProtocolError, match=r"unknown request type 0x12 / request 0x34 \(at byte 11\)"
    ):
        Decoder().feed(command("ver").encode() + b"\x12\x34" + b"\x00" * 6)
    with pytest.raises(ProtocolError, match="payload of 5000 bytes exceeds 1400"):
        Decoder().feed(Packet(RequestType.DOWNLOAD, Request.GETRESPONSE, 0, 0, 5000).encode())


def test_reply_framing_golden_bytes():
    assert reply_lines(["1.947", "602413"]) == b"1.947\r602413\r\x06"
    assert reply_lines([]) == ACK
    assert reply_error(3) == BELL + b"ERR003" + CR


def test_long_replies_are_split_so_the_client_keeps_reading():
    """Non-final pieces: >= 1400 bytes and not ending in CR or ACK (the client stops there)."""
    reply = reply_lines(["x" * 99] * 30)  # 3001 bytes, a CR every 100: byte 1400 would be one
    pieces = split_packets(reply)
    assert [len(p) for p in pieces] == [1401, 1400, 200]
    assert all(len(p) >= MAX_PACKET_BYTES and p[-1:] not in (CR, ACK) for p in pieces[:-1])
    assert b"".join(pieces) == reply and pieces[-1].endswith(ACK)
    assert split_packets(reply_lines(["12"])) == [b"12\r\x06"]
