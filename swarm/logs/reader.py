"""Reading a run log back: messages decoded, per channel, in log-time order."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

from swarm.bus.codec import decode


@dataclass(frozen=True)
class LogMessage:
    topic: str
    log_time_ns: int
    sequence: int
    data: bytes

    @property
    def msg(self) -> dict[str, Any]:
        return decode(self.data)


def iter_messages(path: str | Path) -> Iterator[LogMessage]:
    """Every message of the file in the order it was written."""
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            yield LogMessage(channel.topic, message.log_time, message.sequence, message.data)


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        return {m.name: dict(m.metadata) for m in reader.iter_metadata()}
