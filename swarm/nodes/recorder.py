"""The recorder node: every message of the run's key space into ``run.mcap``.

The recorder is off the lockstep's critical path: it reads its subscription's
FIFO channel from its own loop (no callback thread, no extra queue), runs at a
lower CPU priority so that on a loaded machine the controllers and world go
first, and catches up from the channel's backlog.
"""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

from swarm.logs.writer import Recording, RunLogWriter, write_run_metadata
from swarm.nodes.base import Node, NodeStopped

#: After ``event/done``, keep draining until the bus has been quiet this long (s).
QUIET_S = 0.3
#: Niceness increment of the recorder process (0 to keep the priority).
NICE = 5
_IDLE_S = 0.002


def run_recorder(node: Node, out: Path, config_text: str, config_path: str, seed: int) -> None:
    with contextlib.suppress(OSError):
        os.nice(NICE)
    writer = RunLogWriter(out)
    try:
        write_run_metadata(writer, node.keys.run, config_path, seed, config_text)
        recording = Recording(writer, config_text)
        sub = node.channel(node.keys.all)
        node.announce()
        done_at: float | None = None
        while True:
            if node.stop_reason is not None:
                raise NodeStopped(node.stop_reason, ok=True)
            sample = sub.try_recv()
            if sample is None:
                if done_at is not None and time.monotonic() - done_at > QUIET_S:
                    return
                time.sleep(_IDLE_S)
                continue
            key = str(sample.key_expr)
            if recording.record(key, sample.payload.to_bytes()) is None:
                continue
            if done_at is not None or key.endswith("/event/done"):
                done_at = time.monotonic()
    finally:
        writer.finish()
