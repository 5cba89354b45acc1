"""What a live Foxglove view costs a distributed run: exp7's RTF with and without it.

    python tools/bench/bench_viewer.py [--runs 5] [--config CONFIG] [--stalled]

Runs, alternately in one session, ``swarm up CONFIG --rate max`` and the same with
``--foxglove PORT`` and one client reading every channel (a thread of this
process speaking Foxglove's WebSocket protocol, subscribing to each channel as it
is advertised); with ``--stalled`` the client subscribes and then never reads
(a 4 KiB socket receive buffer). Both record ``run.mcap``; ``real_time_factor`` is simulated s /
wall s as ``result.json`` has it (start-up included). Prints the medians, their
ratio, what the client received and what the viewer says it lost.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from swarm.runner.result import Result, read_result  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def reading_client(port: int, stop: threading.Event, got: list[int],
                   stalled: bool = False) -> None:
    """Connect (retrying), subscribe to every advertised channel, read until closed
    (``stalled``: stop reading once a pose channel is subscribed)."""
    while not stop.is_set():
        sock = socket.socket()
        try:
            if stalled:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            sock.connect(("127.0.0.1", port))
            ws = connect(f"ws://127.0.0.1:{port}", sock=sock, subprotocols=["foxglove.sdk.v1"],
                         open_timeout=2, close_timeout=1, max_queue=1 if stalled else 16
                         ).__enter__()
            break
        except OSError:
            sock.close()
            time.sleep(0.05)
    else:
        return
    with ws:
        next_id = 1
        while not stop.is_set():
            try:
                frame = ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except ConnectionClosed:
                return
            if isinstance(frame, bytes):
                got[0] += 1
                continue
            msg = json.loads(frame)
            if msg["op"] == "advertise":
                subs = [{"id": next_id + i, "channelId": ch["id"]}
                        for i, ch in enumerate(msg["channels"])]
                next_id += len(subs)
                ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                if stalled and any("/pose/" in ch["topic"] for ch in msg["channels"]):
                    stop.wait()
                    return


def one_run(config: str, out: Path, viewed: bool, stalled: bool = False
            ) -> tuple[Result, int, str]:
    cmd = [sys.executable, "-m", "swarm.cli", "up", config, "--out", str(out)]
    stop, got = threading.Event(), [0]
    client = None
    if viewed:
        port = free_port()
        cmd += ["--foxglove", str(port)]
        client = threading.Thread(target=reading_client, args=(port, stop, got, stalled),
                                  daemon=True)
        client.start()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "COLUMNS": "120"}
    try:
        proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True,
                              timeout=300)
    finally:
        stop.set()
        if client is not None:
            client.join(5)
    if proc.returncode != 0:
        raise SystemExit(f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
    log = (out / "logs" / "viewer.log").read_text() if viewed else ""
    return read_result(out / "result.json"), got[0], log


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--config", default="configs/exp7.toml")
    ap.add_argument("--stalled", action="store_true", help="a client that never reads")
    args = ap.parse_args()
    client = "one client that never reads" if args.stalled else "one reading client"
    rtf: dict[str, list[float]] = {"plain": [], "viewed": []}
    startup: dict[str, list[float]] = {"plain": [], "viewed": []}
    tps: dict[str, list[float]] = {"plain": [], "viewed": []}
    received, lost, cpu = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.runs):
            for name in ("plain", "viewed"):
                result, got, log = one_run(args.config, Path(tmp) / f"{name}{k}",
                                           name == "viewed", args.stalled)
                rtf[name].append(result.real_time_factor)
                startup[name].append(result.startup_s)
                tps[name].append(result.lockstep_ticks_per_s)
                if name == "viewed":
                    received.append(got)
                    m = re.search(r"(\d+) of (\d+) ticks' clocks read", log)
                    lost.append(int(m.group(2)) - int(m.group(1)) if m else -1)
                    c = re.search(r"CPU ([\d.]+) s", log)
                    cpu.append(float(c.group(1)) if c else math.nan)
    p, v = statistics.median(rtf["plain"]), statistics.median(rtf["viewed"])
    print(f"{args.config} --rate max, {args.runs} runs each, alternating, recording on")
    print(f"  without --foxglove: RTF median {p:.2f} "
          f"(min {min(rtf['plain']):.2f}, max {max(rtf['plain']):.2f})")
    print(f"  --foxglove, {client}: RTF median {v:.2f} "
          f"(min {min(rtf['viewed']):.2f}, max {max(rtf['viewed']):.2f})")
    print(f"  ratio viewed / plain: {v / p:.3f}")
    for name in ("plain", "viewed"):
        print(f"  {name}: start-up median {statistics.median(startup[name]):.2f} s, "
              f"lockstep median {statistics.median(tps[name]):.0f} ticks/s")
    print(f"  client received {statistics.median(received):.0f} messages per run (median); "
          f"viewer lost {lost} clocks to its full ring")
    print(f"  viewer process CPU (start-up included): median {statistics.median(cpu):.2f} s "
          f"per run")


if __name__ == "__main__":
    main()
