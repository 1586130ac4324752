"""A real TCP server on loopback, driven by the unmodified dls-pmaclib client."""

from __future__ import annotations

import asyncio
import contextlib
import random
import socket
import threading

import pytest
from dls_pmaclib.dls_pmacremote import PmacEthernetInterface

from hw_adapter.protocol import command
from hw_adapter.server import PmacServer
from hw_adapter.servo import ServoCore


@pytest.fixture
def server():
    loop = asyncio.new_event_loop()
    srv = PmacServer(ServoCore(), port=0, lockstep_port=0)
    loop.run_until_complete(srv.start())
    thread = threading.Thread(target=loop.run_forever, daemon=True)
    thread.start()
    yield srv
    asyncio.run_coroutine_threadsafe(srv.close(), loop).result(5)
    loop.call_soon_threadsafe(loop.stop)
    thread.join(5)
    loop.close()


def client(srv) -> PmacEthernetInterface:
    pmac = PmacEthernetInterface(timeout=5.0)
    pmac.setConnectionParams("127.0.0.1", srv.port)
    assert pmac.connect() is None
    return pmac


def test_dls_pmaclib_connects_and_talks_to_the_simulated_controller(server):
    pmac = client(server)
    assert pmac.getPmacModelCode() == 602413
    assert pmac.getNumberOfAxes() == 8
    reply, ok = pmac.sendCommand("#1p")
    assert (
        ok
        and reply.endswith("\r\x06")
        and float(reply[:-2]) == pytest.approx(server.core.position_counts(0), abs=1 / 32)
    )
    assert pmac.sendCommand("m162")[0].endswith("\r\x06")
    reply, ok = pmac.sendCommand("#1O10#2O-10 #1?#2? i130")
    assert ok and len(reply.split("\r")) == 4 and server.core.motors[1].dac == -2048
    reply, ok = pmac.sendCommand("nonsense")
    assert ok and reply == "\x07ERR003\r"  # the client reports success; the text carries the error
    assert pmac.sendCommand("p1..64=123456.789012 p65..128=-98765.4321")[0] == "\x06"
    long_reply, ok = pmac.sendCommand("p1..64 p65..128")  # 128 values, about 1.7 kB
    assert (
        ok
        and len(long_reply) > 1400
        and long_reply.endswith("\x06")
        and "WARNING" not in long_reply
    )
    values = long_reply.split("\r")[:-1]
    assert values == ["123456.789012"] * 64 + ["-98765.4321"] * 64
    pmac.disconnect()


def test_lockstep_side_channel_advances_simulated_time_only_when_asked(server):
    with socket.create_connection(("127.0.0.1", server.side_port), timeout=5) as s:
        f = s.makefile("rwb")
        f.write(b"TIME\n")
        f.flush()
        assert f.readline() == b"0\n"
        f.write(b"ADVANCE 25\n")
        f.flush()
        assert f.readline() == b"OK 25\n"
        f.write(b"JUMP\n")
        f.flush()
        assert f.readline().startswith(b"ERR")


def test_side_channel_answers_every_line_of_a_batch_in_order_and_skips_an_over_long_line(server):
    with socket.create_connection(("127.0.0.1", server.side_port), timeout=5) as s:
        f = s.makefile("rwb")
        f.write(b"ADVANCE 2\nTIME\nADVANCE 3\n")
        f.flush()
        assert [f.readline() for _ in range(3)] == [b"OK 2\n", b"2\n", b"OK 5\n"]
        f.write(b"T" * 10_000 + b"\nTIME\n")
        f.flush()
        assert f.readline() == b"ERR line longer than 4096 bytes\n"
        assert f.readline() == b"5\n"  # the next line is served again


def test_server_survives_random_bytes_and_keeps_serving(server):
    rng = random.Random(11)
    for _ in range(20):
        with socket.create_connection(("127.0.0.1", server.port), timeout=5) as s:
            s.sendall(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))))
            s.settimeout(0.5)
            with contextlib.suppress(TimeoutError, ConnectionError):
                s.recv(4096)
    # a truncated frame, then close
    with socket.create_connection(("127.0.0.1", server.port), timeout=5) as s:
        s.sendall(command("ver").encode()[:6])
    pmac = client(server)
    assert pmac.sendCommand("ver")[0] == "1.947\r\x06"
    pmac.disconnect()


def test_several_clients_at_once_keep_their_own_modal_addressing(server):
    a, b = client(server), client(server)
    assert a.sendCommand("#3")[0] == "\x06" and b.sendCommand("#5")[0] == "\x06"
    a.sendCommand("O10")  # open loop on a's motor 3, not on b's motor 5
    b.sendCommand("O-20")
    assert server.core.motors[2].dac == 2048 and server.core.motors[4].dac == -4096
    # variables are shared, addressing is not
    assert a.sendCommand("i130")[0] == b.sendCommand("i130")[0]
    a.disconnect()
    b.disconnect()
