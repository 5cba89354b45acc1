"""The run log: the run's bus messages in one MCAP file, one channel per key.

Bus messages keep their msgpack bytes as they travelled (message encoding
``msgpack``, no schema), but for the lockstep's, which are one record a tick
each (:mod:`swarm.logs.layout`: the clock, world's notes of the poses, the
tick's commands, each as its controller sent it; the clock's and the commands'
bytes laid out as planes, which the reader gives back as they were); log and publish
time are the simulated time the payload carries, in integer nanoseconds.
Beside them, :class:`Recording` adds channels that Foxglove decodes
(``/foxglove/...``, JSON, see :mod:`swarm.logs.foxglove`). The effective
config, the seed, the software version, the host and the log's layout are MCAP
metadata.

Chunks are compressed with zstd (:data:`COMPRESSION`; measured against lz4 and
none in ``tools/bench/bench_logs.py``: a quarter fewer bytes than lz4, for
≈ 0.2 ms a tick more at 1,000 robots) and bounded twice: by
``chunk_size`` bytes before compression and by ``flush_every_s`` of simulated
time (the writer closes the chunk and flushes the file), so a killed recorder
loses at most the chunk it was filling; ``swarm log recover`` rewrites such a
file into a valid one.
"""

from __future__ import annotations

import platform
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, BinaryIO

from mcap.writer import CompressionType, Writer

from swarm import __version__
from swarm.bus.codec import CodecError, decode
from swarm.logs import foxglove as fg
from swarm.logs.layout import LOG_LAYOUT, PLANES_SINCE, log_record, planed_leaf
from swarm.logs.mirror import Fox, FoxgloveMirror

CHUNK_SIZE = 1024 * 1024
FLUSH_EVERY_S = 1.0
#: How chunks are compressed (reading needs the ``zstandard`` package, a core
#: dependency of swarm's, as of mcap's).
COMPRESSION = CompressionType.ZSTD


class RunLogWriter:
    """The MCAP file of a run; ``layout``: the log layout it is written in (today's,
    :data:`~swarm.logs.layout.LOG_LAYOUT`; 2 writes the clock and the commands as they
    came, as the release before did: the tests' logs of that release)."""

    def __init__(self, path: Path, chunk_size: int = CHUNK_SIZE,
                 flush_every_s: float = FLUSH_EVERY_S,
                 compression: CompressionType = COMPRESSION, layout: int = LOG_LAYOUT) -> None:
        self.path = path
        self.layout = layout
        self._fh: BinaryIO = open(path, "wb")  # noqa: SIM115 - closed in finish()
        self._writer = Writer(self._fh, chunk_size=chunk_size, compression=compression)
        self._writer.start(profile="", library=f"swarm {__version__}")
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._sequence: dict[int, int] = {}
        self._flush_ns = round(flush_every_s * 1e9)
        self._last_flush_ns = 0
        self.count = 0

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, data)

    def _channel(self, topic: str, encoding: str, schema: str | None) -> int:
        channel = self._channels.get(topic)
        if channel is None:
            schema_id = 0
            if schema is not None:
                schema_id = self._schemas.get(schema, 0)
                if not schema_id:
                    schema_id = self._writer.register_schema(
                        schema, "jsonschema", fg.dumps(fg.SCHEMAS[schema]))
                    self._schemas[schema] = schema_id
            channel = self._writer.register_channel(topic=topic, message_encoding=encoding,
                                                    schema_id=schema_id)
            self._channels[topic] = channel
            self._sequence[channel] = 0
        return channel

    def write(self, topic: str, log_time_ns: int, data: bytes, encoding: str = "msgpack",
              schema: str | None = None) -> None:
        channel = self._channel(topic, encoding, schema)
        seq = self._sequence[channel]
        self._sequence[channel] = seq + 1
        self._writer.add_message(channel, log_time_ns, data, log_time_ns, seq)
        self.count += 1
        if log_time_ns - self._last_flush_ns >= self._flush_ns:
            self._last_flush_ns = log_time_ns
            self._writer.flush()

    def finish(self) -> None:
        if self._fh.closed:
            return
        self._writer.finish()
        self._fh.close()


def write_run_metadata(writer: RunLogWriter, run: str, config_path: str, seed: int,
                       config_text: str, fork: Mapping[str, str] | None = None) -> None:
    """The run's identity, the log's layout and the effective config, as MCAP metadata
    records; ``fork``: a fork's parent (``parent_run``, ``parent_file``, ``tick``: the
    log starts there)."""
    writer.add_metadata("swarm", {"config_path": config_path, "seed": str(seed), "run": run,
                                  "version": __version__, "host": platform.node(),
                                  "log_layout": str(writer.layout)})
    writer.add_metadata("config", {"toml": config_text})
    if fork:
        writer.add_metadata("fork", dict(fork))


class Recording:
    """Writes bus messages and the Foxglove channels derived from them
    (:class:`~swarm.logs.mirror.FoxgloveMirror`: ``/foxglove/pose/<robot>``,
    ``/foxglove/path``, ``/foxglove/scene``, ``/foxglove/log``).

    ``live(log time ns, messages)``, if given, gets the same Foxglove messages
    and the live-only errors (a live server, fed by the in-process run);
    ``scene_every``: the scene's interval in ticks, if not the mirror's own.
    """

    def __init__(self, writer: RunLogWriter, config_text: str,
                 live: Callable[[int, list[Fox]], None] | None = None,
                 scene_every: int | None = None) -> None:
        self.writer = writer
        self.mirror = FoxgloveMirror.from_text(config_text, scene_every)
        self.live = live

    def record(self, topic: str, data: bytes, t: float | None = None,
               fields: Mapping[str, Any] | None = None) -> Mapping[str, Any] | None:
        """Write one bus message (and what Foxglove should see of it); returns it decoded.

        A caller that knows the payload is valid and its time ``t`` (s) passes it:
        a message no Foxglove channel is made from (``notes``, ``cmds``) is then
        written as it is, not decoded again (then None is returned). One that has it
        decoded already passes ``fields`` too (what :func:`~swarm.bus.codec.decode`
        would give, or the part the mirror reads: a clock's ``tick`` and ``poses``),
        and it is not decoded again either.
        """
        leaf = topic.split("/")[2:]
        planed = planed_leaf(topic) if self.writer.layout >= PLANES_SINCE else None
        logged = data if planed is None else log_record(planed, data)
        if t is not None and not self.mirror.shows(leaf):
            self.writer.write(topic, round(t * 1e9), logged)
            return None
        if fields is None or t is None:
            try:
                fields = decode(data)
            except CodecError:
                return None
            t = float(fields.get("t", 0.0))
        t_ns = round(t * 1e9)
        self.writer.write(topic, t_ns, logged)
        fox = self.mirror.convert(leaf, t, fields)
        for fox_topic, schema, body in fox:
            self.writer.write(fox_topic, t_ns, body, "json", schema)
        if self.live is not None:
            self.live(t_ns, fox + self.mirror.errors(leaf, t, fields))
        return fields
