"""The recorder node: every message of the run's key space into ``run.mcap``."""

from __future__ import annotations

import platform
import queue
from pathlib import Path

import zenoh

from swarm import __version__
from swarm.bus.codec import CodecError, decode
from swarm.logs.writer import RunLogWriter
from swarm.nodes.base import Node

#: After ``event/done``, keep draining until the bus has been quiet this long (s).
QUIET_S = 0.3


def run_recorder(node: Node, out: Path, config_text: str, config_path: str, seed: int) -> None:
    raw: queue.Queue = queue.Queue()

    def on_sample(sample: zenoh.Sample) -> None:
        raw.put((str(sample.key_expr), sample.payload.to_bytes()))

    writer = RunLogWriter(out)
    try:
        writer.add_metadata("swarm", {"config_path": config_path, "seed": str(seed),
                                      "run": node.keys.run, "version": __version__,
                                      "host": platform.node()})
        writer.add_metadata("config", {"toml": config_text})
        node.subscribe(node.keys.all, on_sample)
        node.announce()
        done = False
        while True:
            try:
                key, data = raw.get(timeout=QUIET_S if done else 5.0)
            except queue.Empty:
                if done:
                    return
                continue
            try:
                msg = decode(data)
            except CodecError:
                continue
            t = float(msg.get("t", 0.0))
            writer.write(key, round(t * 1e9), data)
            if key.endswith("/event/done"):
                done = True
    finally:
        writer.finish()
