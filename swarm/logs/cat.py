"""``swarm log cat FILE [--topic GLOB] [--start S --end S] [--format text|ndjson]``.

A ``--topic`` that names ``pose/`` or ``cmd/`` (``'*/pose/f1'``) reads a log laid
out per tick as per-robot channels (:mod:`swarm.logs.perrobot`): a robot's
``pose/<robot>`` and ``cmd/<robot>`` messages as a log of the per-robot layout
held them, beside the real channels the glob matches, in log-time order.
"""

from __future__ import annotations

import heapq
import json
import sys
from pathlib import Path
from typing import TextIO

from swarm.logs.perrobot import names_per_robot, per_robot_messages
from swarm.logs.reader import RunLog, decode_payload, short_topic


def cat(path: str | Path, topic: str | None, start: float | None, end: float | None,
        fmt: str, out: TextIO = sys.stdout) -> int:
    start_ns = None if start is None else round(start * 1e9)
    end_ns = None if end is None else round(end * 1e9)
    with RunLog(path) as log:
        messages = log.messages(pattern=topic, start_ns=start_ns, end_ns=end_ns)
        if topic is not None and names_per_robot(topic):
            # a tie in time: the bus channel first, as the recorder wrote it before
            # the Foxglove message derived from it
            messages = heapq.merge(per_robot_messages(log, topic, start_ns, end_ns),
                                   messages, key=lambda m: m.log_time_ns)
        for m in messages:
            body = decode_payload(m.encoding, m.data)
            if isinstance(body, dict):
                body.pop("_v", None)
            if fmt == "ndjson":
                out.write(json.dumps({"topic": m.topic, "t": m.t, "sequence": m.sequence,
                                      "message": body}, separators=(",", ":")) + "\n")
            else:
                out.write(f"{m.t:10.3f}  {short_topic(m.topic)}  "
                          f"{json.dumps(body, separators=(', ', ': '))}\n")
    return 0
