"""``swarm log recover FILE [-o OUT]``: rewrite a truncated log into a valid one.

A recorder killed mid-run leaves a file without summary or footer, and a
partly written last chunk. The scan keeps every record before the first broken
one (complete chunks hold their messages whole) and writes them anew, with a
summary, to OUT (default ``FILE`` with ``.recovered.mcap``).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from mcap.writer import Writer

from swarm.files import make_parent_folder
from swarm.logs.reader import ScanResult, scan
from swarm.logs.writer import CHUNK_SIZE, COMPRESSION


@dataclass
class Recovered:
    out: Path
    messages: int
    channels: int
    last_time_s: float
    bytes_in: int
    bytes_scanned: int
    was_complete: bool
    error: str


def recover(path: str | Path, out: str | Path | None = None) -> Recovered:
    path = Path(path)
    out = Path(out) if out else path.with_suffix(".recovered.mcap")
    if out.resolve() == path.resolve():
        raise ValueError("the output must be another file than the input")
    make_parent_folder(out)
    sc = scan(path)
    tmp = out.with_name(out.name + ".part")
    try:
        kept = _write(tmp, path, sc)
        tmp.replace(out)
    except BaseException:
        tmp.unlink(missing_ok=True)  # nothing half-written is left
        raise
    last = max((m.log_time for m in sc.messages), default=0) / 1e9
    return Recovered(out, kept, len(Counter(m.channel_id for m in sc.messages)), last,
                     path.stat().st_size, sc.bytes_read, sc.complete, sc.error)


def _write(tmp: Path, path: Path, sc: ScanResult) -> int:
    """The recovered log of ``path`` (scanned: ``sc``) into ``tmp``; the messages kept."""
    with open(tmp, "wb") as fh:
        w = Writer(fh, chunk_size=CHUNK_SIZE, compression=COMPRESSION)
        w.start(profile="", library="swarm log recover")
        schema_ids = {sid: w.register_schema(s.name, s.encoding, s.data)
                      for sid, s in sc.schemas.items()}
        channel_ids = {cid: w.register_channel(c.topic, c.message_encoding,
                                               schema_ids.get(c.schema_id, 0), c.metadata)
                       for cid, c in sc.channels.items()}
        for meta in sc.metadata:
            w.add_metadata(meta.name, dict(meta.metadata))
        kept = 0
        for m in sc.messages:
            if m.channel_id in channel_ids:
                w.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time,
                              m.sequence)
                kept += 1
        w.add_metadata("recovered", {"from": str(path), "messages": str(kept),
                                     "error": sc.error or "none"})
        w.finish()
    return kept
