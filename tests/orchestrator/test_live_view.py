"""`wdpr-cosim run --live`: a real WebSocket client subscribes while the run goes and receives
the log's own messages."""

from __future__ import annotations

import asyncio
import json
import struct
import subprocess
import sys
from pathlib import Path

import websockets
from mcap.reader import make_reader

from tests.orchestrator.conftest import short_scenario

REPO = Path(__file__).resolve().parents[2]
TOPICS = ("/plant/state", "/reference", "/foxglove/end_effector")


async def _watch(url: str) -> tuple[set[str], list[tuple[str, int, bytes]]]:
    """Connect, subscribe to TOPICS, collect (topic, log time, payload) until the server closes."""
    advertised, received, topics = set(), [], {}
    for _ in range(100):  # the server may not listen yet
        try:
            ws = await websockets.connect(
                url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"]
            )
            break
        except OSError:
            await asyncio.sleep(0.1)
    async with ws:
        try:
            async for frame in ws:
                if isinstance(frame, str):
                    message = json.loads(frame)
                    if message.get("op") == "advertise":
                        wanted = []
                        for channel in message["channels"]:
                            advertised.add(channel["topic"])
                            if channel["topic"] in TOPICS:
                                topics[len(topics) + 1] = channel["topic"]
                                wanted.append({"id": len(topics), "channelId": channel["id"]})
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": wanted}))
                elif frame[0] == 1:  # message data: opcode, subscription id, log time, payload
                    _, subscription, log_time = struct.unpack_from("<BIQ", frame)
                    received.append((topics[subscription], log_time, bytes(frame[13:])))
        except websockets.ConnectionClosed:
            pass
    return advertised, received


def test_a_websocket_client_receives_the_logs_messages_while_the_run_goes(built_fmus, tmp_path):
    scenario = short_scenario(tmp_path, "prototype-1dof", built_fmus, stop_time_s=20.0)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "orchestrator.commands.cli",
            "run",
            str(scenario),
            "--out",
            str(out),
            "--quiet",
            "--live",
            "--live-port",
            "0",
        ],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        url = None
        for line in proc.stdout:
            if "live view: " in line:
                url = line.split("live view: ")[1].split()[0]
                break
        assert url is not None and url.startswith("ws://127.0.0.1:")
        advertised, received = asyncio.run(_watch(url))
        rest, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, rest + err
    assert {
        "/plant/state",
        "/plant/tensions",
        "/controller/output",
        "/foxglove/wires",
    } <= advertised
    assert sum(topic == "/plant/state" for topic, _, _ in received) >= 10
    logged = {}
    with open(out / "run.mcap", "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=list(TOPICS)):
            logged[(channel.topic, message.log_time)] = message.data
    for topic, log_time, payload in received:
        if topic == "/foxglove/end_effector" and (topic, log_time) not in logged:
            continue  # the log has the 3D scene every 20 ms of simulated time, the live view every 20 ms of wall time
        assert logged[(topic, log_time)] == payload, (topic, log_time)
