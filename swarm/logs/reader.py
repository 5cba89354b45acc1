"""Reading a run log back: fast from the summary section, by a scan when it has none.

A finished file has a summary (channels, statistics, chunk and metadata
indexes), so counts and the time range come without reading a message, and
messages of one channel at one time are found through the chunk indexes. A
file whose writer was killed has none; it is then read by a linear scan that
stops at the first incomplete record (everything before it is intact).
"""

from __future__ import annotations

import fnmatch
import json
import tomllib
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader
from mcap.summary import Summary

from swarm.bus.codec import CodecError, decode
from swarm.config import Config, ConfigError, parse_config, to_scenario
from swarm.logs.layout import bus_payload_of


@dataclass(frozen=True)
class LogMessage:
    """A message of the log; ``data`` the payload as it crossed the bus (a clock's and a
    ``cmds``' rebuilt from their planes: swarm.logs.layout)."""

    topic: str
    log_time_ns: int
    sequence: int
    data: bytes
    encoding: str = "msgpack"

    @property
    def msg(self) -> dict[str, Any]:
        value = json.loads(self.data) if self.encoding == "json" else decode(self.data)
        if not isinstance(value, dict):
            raise CodecError(f"{self.topic}: the payload is no map")
        return value

    @property
    def t(self) -> float:
        return self.log_time_ns / 1e9


def decode_payload(encoding: str, data: bytes) -> Any:
    """A log message for people and JSON (``swarm log cat``, the viewer's inspector):
    a bin field (the commands of a per-tick ``cmds`` message) as what it holds."""
    try:
        return _readable(json.loads(data) if encoding == "json" else decode(data))
    except (CodecError, ValueError):
        return {"_undecodable": data.hex()[:64]}


def _readable(value: Any) -> Any:
    if isinstance(value, bytes):
        try:
            return _readable(decode(value))
        except CodecError:
            return {"_undecodable": value.hex()[:64]}
    if isinstance(value, list):
        return [_readable(v) for v in value]
    if isinstance(value, dict):
        return {k: _readable(v) for k, v in value.items()}
    return value


@dataclass
class ScanResult:
    """What a linear scan found: every complete record before the first broken one."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    complete: bool = False  # the file ended with a proper footer
    error: str = ""
    bytes_read: int = 0


def scan(path: str | Path, keep_messages: bool = True) -> ScanResult:
    """Read records in file order until the end or the first broken record."""
    out = ScanResult()
    with open(path, "rb") as fh:
        reader = StreamReader(fh, emit_chunks=False, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    out.schemas[record.id] = record
                elif isinstance(record, Channel):
                    out.channels[record.id] = record
                elif isinstance(record, Message):
                    if keep_messages:
                        out.messages.append(record)
                    else:
                        out.messages.append(Message(
                            channel_id=record.channel_id, log_time=record.log_time, data=b"",
                            publish_time=record.publish_time, sequence=record.sequence))
                elif isinstance(record, Metadata):
                    out.metadata.append(record)
                elif type(record).__name__ == "Footer":
                    out.complete = True
        except (McapError, ValueError, EOFError, OSError, KeyError) as exc:
            out.error = f"{type(exc).__name__}: {exc}"
        except Exception as exc:
            out.error = f"{type(exc).__name__}: {exc}"
        out.bytes_read = fh.tell()
    return out


@dataclass
class ChannelInfo:
    topic: str
    encoding: str
    schema: str
    count: int
    first_ns: int | None = None
    last_ns: int | None = None


class RunLog:
    """One MCAP file, read lazily."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._fh = open(self.path, "rb")  # noqa: SIM115 - closed in close()
        self._reader = make_reader(self._fh, validate_crcs=True)
        try:
            self.summary = self._reader.get_summary()
        except (McapError, ValueError, EOFError):
            self.summary = None
        self._scan: ScanResult | None = None

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> RunLog:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    @property
    def indexed(self) -> bool:
        return self.summary is not None and self.summary.statistics is not None

    def _indexed_summary(self) -> tuple[Summary, Statistics]:
        """The summary and its statistics (only where :attr:`indexed`)."""
        s = self.summary
        assert s is not None and s.statistics is not None, "an unindexed file has no summary"
        return s, s.statistics

    def _scanned(self) -> ScanResult:
        if self._scan is None:
            self._scan = scan(self.path)
        return self._scan

    # -- overview -------------------------------------------------------------
    def channels(self) -> list[ChannelInfo]:
        if self.indexed:
            s, stats = self._indexed_summary()
            out = []
            for cid, ch in s.channels.items():
                schema = s.schemas.get(ch.schema_id)
                out.append(ChannelInfo(ch.topic, ch.message_encoding,
                                       schema.name if schema else "",
                                       stats.channel_message_counts.get(cid, 0)))
            return out
        sc = self._scanned()
        counts = Counter(m.channel_id for m in sc.messages)
        first: dict[int, int] = {}
        last: dict[int, int] = {}
        for m in sc.messages:
            first.setdefault(m.channel_id, m.log_time)
            last[m.channel_id] = m.log_time
        return [ChannelInfo(ch.topic, ch.message_encoding,
                            sc.schemas[ch.schema_id].name if ch.schema_id in sc.schemas else "",
                            counts.get(cid, 0), first.get(cid), last.get(cid))
                for cid, ch in sc.channels.items()]

    def time_range_ns(self) -> tuple[int, int]:
        if self.indexed:
            st = self._indexed_summary()[1]
            return st.message_start_time, st.message_end_time
        times = [m.log_time for m in self._scanned().messages]
        return (min(times), max(times)) if times else (0, 0)

    def message_count(self) -> int:
        if self.indexed:
            return self._indexed_summary()[1].message_count
        return len(self._scanned().messages)

    def metadata(self) -> dict[str, dict[str, str]]:
        if self.indexed:
            return {m.name: dict(m.metadata) for m in self._reader.iter_metadata()}
        return {m.name: dict(m.metadata) for m in self._scanned().metadata}

    # -- messages -------------------------------------------------------------
    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 end_ns: int | None = None, pattern: str | None = None,
                 reverse: bool = False) -> Iterator[LogMessage]:
        """Messages in log-time order (file order for an unindexed file)."""
        wanted = set(topics) if topics is not None else None
        if pattern is not None:
            matched = {c.topic for c in self.channels() if fnmatch.fnmatchcase(c.topic, pattern)}
            wanted = matched if wanted is None else wanted & matched
        if self.indexed:
            for _schema, ch, m in self._reader.iter_messages(
                    topics=sorted(wanted) if wanted is not None else None,
                    starting_at=start_ns, ending_at=end_ns, reverse=reverse):
                yield LogMessage(ch.topic, m.log_time, m.sequence,
                                 bus_payload_of(ch.topic, m.data), ch.message_encoding)
            return
        sc = self._scanned()
        seq = reversed(sc.messages) if reverse else sc.messages
        for m in seq:
            channel = sc.channels.get(m.channel_id)
            if channel is None or (wanted is not None and channel.topic not in wanted):
                continue
            if (start_ns is not None and m.log_time < start_ns) or \
                    (end_ns is not None and m.log_time > end_ns):
                continue
            yield LogMessage(channel.topic, m.log_time, m.sequence,
                             bus_payload_of(channel.topic, m.data), channel.message_encoding)

    def topic(self, suffix: str) -> str | None:
        """The full topic ending in ``/suffix`` (e.g. ``event/done``), if any."""
        for c in self.channels():
            if c.topic.endswith("/" + suffix) and c.topic.startswith("swarm/"):
                return c.topic
        return None

    def config(self) -> Config | None:
        """The run's effective config, from the log's metadata (None if it has none)."""
        meta = self.metadata()
        if "config" not in meta:
            return None
        return parse_config(tomllib.loads(meta["config"]["toml"]), f"{self.path} (metadata)",
                            laws=False)

    def slots(self, cfg: Config) -> dict[str, tuple[float, float]]:
        """Every follower's (d, φ): the config's, then those of robots that joined."""
        slots = to_scenario(cfg).slot_map(joins=False)
        join = self.topic("event/join")
        for m in self.messages([join] if join else []):
            slots[m.msg["robot"]] = (float(m.msg["d"]), float(m.msg["phi"]))
        return slots

    @staticmethod
    def references(cfg: Config) -> dict[str, str]:
        """Every follower's reference (the leader, or a follower: a chain) of the config;
        one that joined by hand keeps formation on the leader."""
        return to_scenario(cfg).reference_map()

    def last(self, suffix: str) -> LogMessage | None:
        topic = self.topic(suffix)
        if topic is None:
            return None
        return next(self.messages([topic], reverse=True), None)

    def at(self, topic: str, t_ns: int) -> LogMessage | None:
        """The last message of ``topic`` at or before ``t_ns`` (else the first after)."""
        before = next(self.messages([topic], end_ns=t_ns, reverse=True), None)
        return before or next(self.messages([topic], start_ns=t_ns), None)


def iter_messages(path: str | Path) -> Iterator[LogMessage]:
    """Every message of the file in file order (tests, comparisons)."""
    with RunLog(path) as log:
        if log.indexed:
            with open(path, "rb") as fh:
                reader = make_reader(fh, validate_crcs=True)
                for _s, ch, m in reader.iter_messages(log_time_order=False):
                    yield LogMessage(ch.topic, m.log_time, m.sequence,
                                     bus_payload_of(ch.topic, m.data), ch.message_encoding)
            return
        yield from log.messages()


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    with RunLog(path) as log:
        return log.metadata()


def leader_goal(cfg: Config) -> tuple[float, float, float]:
    """The leader's goal pose (x m, y m, θ rad) of a log's config."""
    return to_scenario(cfg).leader_goal


def short_topic(topic: str) -> str:
    """A bus channel without its run prefix (``swarm/<run>/cmd/f1`` -> ``cmd/f1``)."""
    return topic.split("/", 2)[-1] if topic.startswith("swarm/") else topic


def require_summary(log: RunLog) -> None:
    """ValueError (one line) for a log without its summary: one whose writer was killed,
    which a tool that must read every tick of the run refuses rather than half-read."""
    if not log.indexed:
        raise ValueError(f"{log.path}: the log was not finished (no summary: was its "
                         f"recorder killed?); swarm log recover {log.path} writes a "
                         "readable copy of what it holds")


#: The first bytes of every MCAP file.
MCAP_MAGIC = b"\x89MCAP0\r\n"


def check_log_file(path: str, flag: str | None = None) -> Path:
    """``path`` as a log file to read: a ConfigError (one line, naming ``flag`` if the
    path came with one) for a folder, a missing file or a file that is no MCAP."""
    named = path if flag is None else f"{flag}: {path}"
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"{named}: is a folder, not a log file")
    if not p.is_file():
        raise ConfigError(f"{named}: no such file")
    with open(p, "rb") as fh:
        if fh.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise ConfigError(f"{path}: not an MCAP file")
    return p
