"""What the live view costs the master: the default scenario (paper-6dof, 10 s, every step
logged) run with and without `--live`, the live runs with a WebSocket client subscribed to
every topic (as the Foxglove app is), taking turns within each repeat; the stepping time
(wall time less start-up), medians. Target (issue 20): <= 5 % more with the live view.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import sys
import tempfile
import threading
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orchestrator.cosim.run import run_scenario  # noqa: E402
from orchestrator.cosim.scenario import load_scenario  # noqa: E402


def _client(url_box: list, stop: threading.Event, counts: list) -> None:
    import websockets

    async def watch() -> None:
        while not url_box:
            await asyncio.sleep(0.01)
        for _ in range(200):
            try:
                ws = await websockets.connect(url_box[0], subprotocols=["foxglove.sdk.v1"])
                break
            except OSError:
                await asyncio.sleep(0.05)
        async with ws:
            try:
                async for frame in ws:
                    if isinstance(frame, str) and json.loads(frame).get("op") == "advertise":
                        channels = json.loads(frame)["channels"]
                        await ws.send(
                            json.dumps(
                                {
                                    "op": "subscribe",
                                    "subscriptions": [
                                        {"id": i + 1, "channelId": c["id"]}
                                        for i, c in enumerate(channels)
                                    ],
                                }
                            )
                        )
                    elif isinstance(frame, bytes):
                        counts[0] += 1
            except websockets.ConnectionClosed:
                pass

    asyncio.run(watch())


def stepping_s(live: bool, folder: Path) -> tuple[float, int]:
    scenario = load_scenario("paper-6dof")
    url_box: list = []
    counts = [0]
    thread = None
    if live:
        thread = threading.Thread(
            target=_client, args=(url_box, threading.Event(), counts), daemon=True
        )
        thread.start()
    result = run_scenario(
        scenario,
        folder / "run.mcap",
        live=("127.0.0.1", 0) if live else None,
        on_live=url_box.append,
    )
    if thread is not None:
        thread.join(timeout=10)
    return result.wall_s - result.startup_s, counts[0]


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    times: dict[bool, list[float]] = {False: [], True: []}
    received = []
    with tempfile.TemporaryDirectory() as folder:
        stepping_s(False, Path(folder))  # warm: the FMUs' first run in a process
        for _ in range(args.repeats):
            for live in (False, True):
                seconds, count = stepping_s(live, Path(folder))
                times[live].append(seconds)
                if live:
                    received.append(count)
    plain, live = statistics.median(times[False]), statistics.median(times[True])
    print(f"paper-6dof, 10 s logged at every step, medians of {args.repeats}")
    print(f"  without the live view : {plain:.3f} s stepping")
    print(
        f"  with it, one client   : {live:.3f} s stepping ({statistics.median(received):.0f} messages received)"
    )
    print(f"  cost                  : {100 * (live / plain - 1):+.1f} % (target <= 5 %)")


if __name__ == "__main__":
    main()
