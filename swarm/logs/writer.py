"""The run log: every bus message in one MCAP file, one channel per key.

Messages keep their msgpack bytes as they travelled (message encoding
``msgpack``); log and publish time are the simulated time the payload carries,
in integer nanoseconds. The config text and the seed are MCAP metadata.
Chunks are bounded by ``chunk_size`` bytes, so a killed recorder loses at most
the chunk it was filling.
"""

from __future__ import annotations

from pathlib import Path
from typing import BinaryIO

from mcap.writer import CompressionType, Writer

from swarm import __version__

CHUNK_SIZE = 256 * 1024


class RunLogWriter:
    def __init__(self, path: Path, chunk_size: int = CHUNK_SIZE) -> None:
        self.path = path
        self._fh: BinaryIO = open(path, "wb")  # noqa: SIM115 - closed in finish()
        self._writer = Writer(self._fh, chunk_size=chunk_size,
                              compression=CompressionType.NONE)
        self._writer.start(profile="", library=f"swarm {__version__}")
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self.count = 0

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, data)

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._writer.register_channel(topic=topic, message_encoding="msgpack",
                                                    schema_id=0)
            self._channels[topic] = channel
            self._sequence[topic] = 0
        seq = self._sequence[topic]
        self._sequence[topic] = seq + 1
        self._writer.add_message(channel, log_time_ns, data, log_time_ns, seq)
        self.count += 1

    def finish(self) -> None:
        if self._fh.closed:
            return
        self._writer.finish()
        self._fh.close()


def write_run_metadata(writer: RunLogWriter, run: str, config_path: str, seed: int,
                       config_text: str) -> None:
    """The run's identity and its effective config, as MCAP metadata records."""
    import platform

    writer.add_metadata("swarm", {"config_path": config_path, "seed": str(seed), "run": run,
                                  "version": __version__, "host": platform.node()})
    writer.add_metadata("config", {"toml": config_text})
