"""Run logs made in this process for the log tools' tests: an in-process run writing
``run.mcap`` through swarm's own writer, as ``swarm up --in-process`` does (metadata
and Foxglove channels included), without a process or a socket; in today's layout, in
layout 2 (the records as they came) or in either of layout 1's as the release before
layout 2 wrote it (the real things, as those releases wrote them, are
tests/fixtures/logs/)."""

from __future__ import annotations

import struct
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import msgpack
from mcap.reader import make_reader
from mcap.writer import Writer

from swarm.config import config_toml, parse_config, to_scenario
from swarm.logs.layout import LOG_LAYOUT
from swarm.logs.writer import Recording, RunLogWriter, write_run_metadata
from swarm.runner.inprocess import run_in_process
from tests.conftest import CONFIGS
from tests.unit.layout1 import Layout1

#: A joiner at 1 s, so that a log has a robot that is not there from tick 0.
JOIN = {"at": 1.0, "join": {"id": "late", "start": [-2.5, 3.5, 0.0], "d": 2.5,
                             "phi": -0.5236}}


def exp7_doc(max_time_s: float = 3.0, per_tick: bool = False, **faults: Any) -> dict[str, Any]:
    """exp7 cut to ``max_time_s``, with a joiner; logged per tick if ``per_tick``
    (``[log] per_robot_max = 0``); ``faults``: ``[faults]`` keys."""
    doc = tomllib.loads((CONFIGS / "exp7.toml").read_text())
    doc.setdefault("sim", {})["max_time_s"] = max_time_s
    doc["events"] = [JOIN]
    if per_tick:
        doc["log"] = {"per_robot_max": 0}
    if faults:
        doc["faults"] = {**doc.get("faults", {}), **faults}
    return doc


#: The layouts :func:`write_log` writes: today's (first), layout 2 (the clock and the
#: commands as they came) and layout 1's two.
LAYOUTS = ("layout3", "layout2", "per_robot", "per_tick")


def write_log(path: Path, doc: dict[str, Any], seed: int = 0,
              drop: Callable[[str, float], bool] | None = None,
              layout: str = "layout3") -> Path:
    """Run ``doc`` in process and log it at ``path`` in ``layout`` (:data:`LAYOUTS`);
    ``drop(leaf, t)`` True leaves that record out of the log (a log with holes, as a
    lost controller leaves): ``cmd/f1`` per robot, ``cmds`` per tick."""
    cfg = parse_config(doc, "test")
    text = config_toml(cfg)
    # every layout before 3 wrote the clock and the commands as they came
    writer = RunLogWriter(path, layout=LOG_LAYOUT if layout == "layout3" else 2)
    as_layout = Layout1(layout == "per_robot") if layout in ("per_robot", "per_tick") else None
    try:
        if as_layout is None:
            write_run_metadata(writer, "test-1-abcdef", "test.toml", seed, text)
        else:  # that release's metadata: no log_layout
            writer.add_metadata("swarm", {"config_path": "test.toml", "seed": str(seed),
                                          "run": "test-1-abcdef", "version": "0.1.0",
                                          "host": "test"})
            writer.add_metadata("config", {"toml": text})
        recording = Recording(writer, text)

        def sink(leaf: str, t: float, data: bytes) -> None:
            records = [(leaf, t, data)] if as_layout is None else as_layout(leaf, t, data)
            for key, at, payload in records:
                if drop is None or not drop(key, at):
                    recording.record("swarm/test-1-abcdef/" + key, payload, at)

        run_in_process(to_scenario(cfg), seed, keep_trajectory=False, sink=sink)
    finally:
        writer.finish()
    return path


def rewrite_log(src: Path, dst: Path,
                metadata: Callable[[str, dict[str, str]], dict[str, str] | None],
                payload: Callable[[str, bytes], bytes] = lambda _encoding, data: data
                ) -> Path:
    """A copy of the log ``src`` at ``dst`` made with the plain ``mcap`` library: each
    metadata record as ``metadata(name, its map)`` gives it (None: left out), each
    message's bytes as ``payload(its channel's encoding, bytes)`` gives them."""
    with open(src, "rb") as fh, open(dst, "wb") as out:
        reader, writer = make_reader(fh), Writer(out)
        writer.start()
        for m in reader.iter_metadata():
            meta = metadata(m.name, dict(m.metadata))
            if meta is not None:
                writer.add_metadata(m.name, meta)
        channels: dict[int, int] = {}
        for schema, ch, m in reader.iter_messages(log_time_order=False):
            if ch.id not in channels:
                sid = writer.register_schema(schema.name, schema.encoding, schema.data) \
                    if schema else 0
                channels[ch.id] = writer.register_channel(ch.topic, ch.message_encoding, sid)
            writer.add_message(channels[ch.id], m.log_time,
                               payload(ch.message_encoding, m.data), m.publish_time,
                               m.sequence)
        writer.finish()
    return dst


def rewrite_schema(src: Path, dst: Path, version: int) -> Path:
    """A copy of the log whose msgpack payloads say schema ``version`` (``_v``): a log
    as a newer swarm would write it."""
    def payload(encoding: str, data: bytes) -> bytes:
        if encoding != "msgpack":
            return data
        return msgpack.packb({**msgpack.unpackb(data, raw=False), "_v": version},
                             use_bin_type=True)
    return rewrite_log(src, dst, lambda _name, meta: meta, payload)


def source_rows(path: Path) -> tuple[list[tuple[int, float, dict[str, tuple[float, ...]]]],
                                     dict[tuple[str, int], tuple[float, float]]]:
    """What a log holds, read with the plain ``mcap`` and ``msgpack`` libraries (none of
    swarm's reader or codec), to check an export against: every clock's (tick, t,
    poses) in log order, and every logged command's (robot, tick) -> (v, ω)."""
    clocks: list[tuple[int, float, dict[str, tuple[float, ...]]]] = []
    commands: dict[tuple[str, int], tuple[float, float]] = {}
    with open(path, "rb") as fh:
        for _schema, ch, m in make_reader(fh).iter_messages():
            leaf = ch.topic.split("/", 2)[-1]
            if ch.message_encoding != "msgpack":
                continue
            msg = msgpack.unpackb(m.data, raw=False)
            if leaf == "clock":
                n = len(msg["ids"])
                if "xyt_planes" in msg:  # layout 3: byte k of every pose, k = 0 … 23
                    planes = msg["xyt_planes"]
                    msg["xyt"] = bytes(planes[k * n + i] for i in range(n) for k in range(24))
                xyt = struct.unpack(f"<{3 * n}d", msg["xyt"])
                clocks.append((msg["tick"], msg["t"], {
                    r: xyt[3 * i:3 * i + 3] for i, r in enumerate(msg["ids"])}))
            elif leaf.startswith("cmd/"):
                commands[(leaf[4:], msg["tick"])] = (msg["v_lin"], msg["omega"])
            elif leaf == "cmds":
                pairs = msg["cmds"] if "cmds" in msg else unplaned_cmds(msg)
                for robot, data in pairs:
                    cmd = msgpack.unpackb(data, raw=False)
                    commands[(robot, cmd["tick"])] = (cmd["v_lin"], cmd["omega"])
    return clocks, commands


def unplaned_cmds(msg: dict[str, Any]) -> list[tuple[str, bytes]]:
    """A ``cmds`` record of layout 3 as its (robot, payload) pairs, as docs/protocol.md
    describes it: for each payload size, smallest first, byte k of each payload of that
    size in turn."""
    sizes, planes, at = msg["sizes"], msg["cmd_planes"], 0
    payloads: dict[int, list[bytes]] = {}
    for size in sorted(set(sizes)):
        n = sizes.count(size)
        block = planes[at:at + size * n]
        at += size * n
        payloads[size] = [bytes(block[k * n + i] for k in range(size)) for i in range(n)]
    assert at == len(planes)
    return [(robot, payloads[size].pop(0)) for robot, size in zip(msg["ids"], sizes, strict=True)]
