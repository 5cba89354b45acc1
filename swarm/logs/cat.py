"""``swarm log cat FILE [--topic GLOB] [--start S --end S] [--format text|ndjson]``."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TextIO

from swarm.logs.reader import RunLog, decode_payload, short_topic


def cat(path: str | Path, topic: str | None, start: float | None, end: float | None,
        fmt: str, out: TextIO = sys.stdout) -> int:
    with RunLog(path) as log:
        for m in log.messages(pattern=topic,
                              start_ns=None if start is None else round(start * 1e9),
                              end_ns=None if end is None else round(end * 1e9)):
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
