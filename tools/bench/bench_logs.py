"""Log benchmark: write throughput, `swarm log info` on a 1 GB log, the TUI, a tick's bytes.

    python tools/bench/bench_logs.py [--gigabytes 1.0] [--robots 16,128,1000] [--sim-s 10]
                                     [--only writers,info,tui,ticks]

(1) Writes the same 300,000 pose messages (msgpack, as on the bus) three ways:
the mcap library's Writer alone (the baseline), swarm's RunLogWriter (channel
bookkeeping, sequence numbers, sim-time chunk flushes), and swarm's Recording
(RunLogWriter plus the derived Foxglove JSON channels, which doubles the
message count). Prints messages/s and the ratio to the baseline.
(3) Records an in-process run long enough for over a million messages
(column scenario, 16 followers, the goal far away) and times the terminal UI
on it: opening to the first full render, and one scrub step (headless, with
textual's test pilot), against reading that file's summary (the baseline).
(2) Generates a log of about --gigabytes with the mcap library (pose-sized
messages on 21 channels, 256 KiB chunks), then times `swarm log info` (the
whole command, a new process, best of 3) against reading the same file's
summary with the mcap library in a new process (the baseline).
(4) For each size in --robots, the grid scenario (the leader and N - 1 followers)
run in process for --sim-s simulated seconds; its log's records written again
layout 1's way (per robot up to [log] per_robot_max robots, else per tick,
uncompressed, the scene every 10 ticks; tests/unit/layout1.py), layout 2's (the
records as they came, zstd, 256 KiB chunks) and today's (layout 3: byte planes,
1 MiB chunks), uncompressed, with lz4 and with zstd (the writer's): KB a tick and
the CPU of writing them; and world's bus messages of that run (clock, poses,
relayed commands) through the recorder's checks and handlers, against the CPU
of the run itself without a log (the baseline): above 1 the recorder would be
the slower, on its own core.
"""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import tomli_w  # noqa: E402
from mcap.writer import CompressionType, Writer  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from swarm.bus.codec import cmds_msg, decode, pose_msg  # noqa: E402
from swarm.bus.keys import Keys  # noqa: E402
from swarm.bus.messages import ClockMsg, CmdsMsg, PosesMsg, decode_for_key  # noqa: E402
from swarm.config import PER_ROBOT_LOG_MAX, parse_config, to_scenario  # noqa: E402
from swarm.logs.layout import LOG_LAYOUT  # noqa: E402
from swarm.logs.mirror import SCENE_EVERY  # noqa: E402
from swarm.logs.writer import CHUNK_SIZE, Recording, RunLogWriter  # noqa: E402
from swarm.model.scenario import Scenario  # noqa: E402
from swarm.nodes.recorder import Recorder  # noqa: E402
from swarm.runner.inprocess import run_in_process  # noqa: E402
from swarm.runner.scenarios import grid_scenario  # noqa: E402
from tests.unit.layout1 import Layout1, Record  # noqa: E402

N = 300_000
#: The chunk size of the releases before layout 3 (their logs of layouts 1 and 2).
LAYOUT2_CHUNK_SIZE = 256 * 1024
ROBOTS = ["leader", "f1", "f2", "f3", "f4"]
CONFIG = (ROOT / "configs" / "exp7.toml").read_text()


def messages() -> list[tuple[str, int, bytes]]:
    out = []
    for k in range(N // len(ROBOTS)):
        t = k * 0.05
        for r in ROBOTS:
            out.append((f"swarm/bench/pose/{r}", round(t * 1e9),
                        pose_msg(k, t, (1.0 + k * 1e-3, 2.0, 0.3), {"cmd_tick": k - 1})))
    return out


def bench_writers(work: Path) -> list[tuple[str, float, int]]:
    msgs = messages()
    results = []

    t0 = time.perf_counter()
    with open(work / "baseline.mcap", "wb") as fh:
        w = Writer(fh, chunk_size=256 * 1024, compression=CompressionType.NONE)
        w.start()
        channels = {}
        for topic, t_ns, data in msgs:
            cid = channels.get(topic)
            if cid is None:
                cid = channels[topic] = w.register_channel(topic, "msgpack", 0)
            w.add_message(cid, t_ns, data, t_ns)
        w.finish()
    results.append(("mcap Writer alone (baseline)", time.perf_counter() - t0, len(msgs)))

    t0 = time.perf_counter()
    writer = RunLogWriter(work / "swarm.mcap")
    for topic, t_ns, data in msgs:
        writer.write(topic, t_ns, data)
    writer.finish()
    results.append(("swarm RunLogWriter (raw channels)", time.perf_counter() - t0, len(msgs)))

    t0 = time.perf_counter()
    writer = RunLogWriter(work / "recording.mcap")
    rec = Recording(writer, CONFIG)
    for topic, _t_ns, data in msgs:
        rec.record(topic, data)
    writer.finish()
    results.append(("swarm Recording (raw + Foxglove JSON)", time.perf_counter() - t0,
                    writer.count))
    return results


def generate(path: Path, gigabytes: float) -> int:
    target = int(gigabytes * 1e9)
    payload = pose_msg(1, 0.05, (1.0, 2.0, 0.3), {"cmd_tick": 0}) + bytes(180)
    topics = [f"swarm/big/pose/r{i}" for i in range(21)]
    written = 0
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=256 * 1024, compression=CompressionType.NONE)
        w.start()
        ids = [w.register_channel(t, "msgpack", 0) for t in topics]
        k = 0
        while fh.tell() < target:
            t_ns = k * 50_000_000
            for cid in ids:
                w.add_message(cid, t_ns, payload, t_ns)
                written += 1
            k += 1
        w.add_metadata("swarm", {"run": "big", "seed": "0", "config_path": "-",
                                 "version": "bench", "host": "bench"})
        w.finish()
    return written


def best_of(cmd: list[str], n: int = 3) -> float:
    best = float("inf")
    for _ in range(n):
        t0 = time.perf_counter()
        subprocess.run(cmd, capture_output=True, check=True, cwd=ROOT)
        best = min(best, time.perf_counter() - t0)
    return best


def million_message_log(work: Path) -> Path:
    import tomli_w

    from tools.bench.scenarios import column_scenario

    doc = column_scenario(16)
    doc["sim"] = {"max_time_s": 1600.0}
    doc["leader"]["goal"] = [400.5, 0.5, 0.0]
    cfg = work / "long.toml"
    cfg.write_text(tomli_w.dumps(doc))
    out = work / "long"
    subprocess.run([sys.executable, "-m", "swarm.cli", "up", str(cfg), "--in-process",
                    "--out", str(out)], capture_output=True, cwd=ROOT, timeout=1800)
    return out / "run.mcap"


def time_tui(path: Path) -> tuple[float, float, int]:
    import asyncio

    from mcap.reader import make_reader

    from swarm.logs.tui import LogViewer

    with open(path, "rb") as fh:
        count = make_reader(fh).get_summary().statistics.message_count

    async def run() -> tuple[float, float]:
        t0 = time.perf_counter()
        app = LogViewer(path)
        async with app.run_test(size=(130, 42)) as pilot:
            await pilot.pause()
            opened = time.perf_counter() - t0
            t1 = time.perf_counter()
            for _ in range(20):
                await pilot.press("right")
            await pilot.pause()
            step = (time.perf_counter() - t1) / 20
            await pilot.press("q")
        return opened, step

    opened, step = asyncio.run(run())
    return opened, step, count


# -- (4) a tick's bytes and CPU at N robots -------------------------------------------
#: The compressions a log is measured with (the writer's is zstd).
COMPRESSIONS = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4,
                "zstd": CompressionType.ZSTD}


@dataclass
class Tick:
    """One size's figures: ticks; KB a tick by what was written; CPU ms a tick."""

    robots: int
    ticks: int
    run_ms: float = 0.0  # the in-process run without a log, CPU a tick
    kb: dict[str, float] = field(default_factory=dict)
    ms: dict[str, float] = field(default_factory=dict)


def grid_run(robots: int, sim_s: float) -> tuple[Scenario, str]:
    doc = grid_scenario(robots - 1)  # the leader and robots - 1 followers
    sc = dataclasses.replace(to_scenario(parse_config(doc)), max_time_s=sim_s)
    return sc, tomli_w.dumps(doc)


def cpu_of(work: Callable[[], object]) -> float:
    """CPU seconds of ``work()`` in this process."""
    t0 = time.process_time()
    work()
    return time.process_time() - t0


def write_records(path: Path, text: str, records: list[Record], compression: CompressionType,
                  scene_every: int | None = None, layout: int = LOG_LAYOUT,
                  chunk_size: int = CHUNK_SIZE) -> None:
    """The records into a log as the in-process run writes it (Foxglove channels too), in
    log layout ``layout`` (2: the clock and the commands as they came)."""
    writer = RunLogWriter(path, compression=compression, layout=layout, chunk_size=chunk_size)
    recording = Recording(writer, text, scene_every=scene_every)
    for leaf, t, data in records:
        recording.record("swarm/bench-1-x/" + leaf, data, t)
    writer.finish()


def world_messages(records: list[Record]) -> list[tuple[str, bytes]]:
    """What world puts on the bus for the recorder, from the log's records: each tick's
    clock, its ``poses``, and after the next clock the commands of the tick before
    (``cmds``, one relay; the last one after the end)."""
    out: list[tuple[str, bytes]] = []
    to_poses = Layout1(per_robot=False)
    held: list[tuple[str, bytes]] = []
    tick, t = 0, 0.0
    for leaf, t, data in records:
        if leaf == "clock":
            out.append((leaf, data))
            to_poses(leaf, t, data)  # the positions of the tick's poses
            tick = decode(data)["tick"]
            if held:
                out.append(("cmds", cmds_msg(tick, t, held)))
                held = []
        elif leaf == "notes":
            out += [(key, poses) for key, _, poses in to_poses(leaf, t, data)]
        elif leaf == "cmds":
            held = [(r, cmd) for r, cmd in decode(data)["cmds"]]
        else:
            out.append((leaf, data))
    out.append(("cmds", cmds_msg(tick, t, held, last=True)))
    return out


class _NoSamples:
    """A subscription that holds nothing (the recorder's snapshot channel, read as it
    finishes: the bench hands it every message itself)."""

    def try_recv(self) -> None:
        return None


class _BenchNode:
    """What the recorder asks of its node in its handlers: the run's keys, a count of
    refused payloads (and the subscriptions, empty here)."""

    keys = Keys("bench-1-x")
    rejected = 0

    def channel(self, _key: str) -> _NoSamples:
        return _NoSamples()

    def on_message(self, _key: str, _callback: object) -> None:
        return None

    def reject(self, _exc: object) -> None:
        self.rejected += 1


def record_as_the_recorder(path: Path, text: str, bus: list[tuple[str, bytes]]) -> None:
    """World's messages through the recorder's loop body (check, then the handler of the
    message's kind: swarm.nodes.recorder.Recorder) into a log: a recorder that
    never waits for the bus."""
    node = _BenchNode()
    writer = RunLogWriter(path)
    recorder = Recorder(node, Recording(writer, text))  # type: ignore[arg-type]
    handlers = {PosesMsg: recorder.on_poses, CmdsMsg: recorder.on_cmds}
    prefix = node.keys.prefix + "/"
    for leaf, data in bus:
        decoded = decode_for_key(leaf.split("/"), data)
        if isinstance(decoded, ClockMsg):
            continue  # the recorder takes none: it makes each from world's poses
        handlers.get(type(decoded), recorder.on_other)(prefix + leaf, data, decoded)
    recorder.flush()
    writer.finish()
    assert node.rejected == 0


def measure_ticks(work: Path, robots: int, sim_s: float) -> Tick:
    sc, text = grid_run(robots, sim_s)
    records: list[Record] = []
    plain = cpu_of(lambda: run_in_process(sc, 0, keep_trajectory=False))
    outcome = run_in_process(sc, 0, keep_trajectory=False,
                             sink=lambda leaf, t, data: records.append((leaf, t, data)))
    ticks = outcome.ticks + 1
    row = Tick(robots, ticks, 1e3 * plain / ticks)
    path = work / f"t{robots}.mcap"

    def kb() -> float:
        return path.stat().st_size / ticks / 1e3

    layout1 = Layout1(per_robot=robots <= PER_ROBOT_LOG_MAX)
    before = [r for record in records for r in layout1(*record)]
    row.ms["before"] = 1e3 * cpu_of(lambda: write_records(  # as it came, as layout 2 did
        path, text, before, CompressionType.NONE, SCENE_EVERY, layout=2,
        chunk_size=LAYOUT2_CHUNK_SIZE)) / ticks
    row.kb["before"] = kb()
    row.ms["layout2"] = 1e3 * cpu_of(lambda: write_records(
        path, text, records, CompressionType.ZSTD, layout=2,
        chunk_size=LAYOUT2_CHUNK_SIZE)) / ticks
    row.kb["layout2"] = kb()
    for name, compression in COMPRESSIONS.items():
        row.ms[name] = 1e3 * cpu_of(lambda c=compression: write_records(  # type: ignore[misc]
            path, text, records, c)) / ticks
        row.kb[name] = kb()
    bus = world_messages(records)
    row.ms["recorder"] = 1e3 * cpu_of(lambda: record_as_the_recorder(path, text, bus)) / ticks
    row.kb["recorder"] = kb()
    return row


def tick_tables(rows: list[Tick], sim_s: float) -> tuple[Table, Table]:
    """KB a tick by how the records were written; CPU ms a tick of writing them."""
    size = Table(title=f"KB a logged tick, grid scenario, {sim_s:g} s simulated (the same "
                       "run's records each way)")
    cpu = Table(title="CPU ms a tick: writing the log in process, the recorder's checks and "
                      "handlers, against the run itself (no log), in this run")
    for col in ("robots", "ticks", "layout 1", "layout 2 (zstd)", "layout 3, none", "lz4",
                "zstd", "zstd / layout 2"):
        size.add_column(col, justify="right")
    for col in ("robots", "layout 2 (zstd)", "none", "lz4", "zstd", "recorder (zstd)",
                "run, no log", "recorder / run"):
        cpu.add_column(col, justify="right")
    for r in rows:
        size.add_row(f"{r.robots:,}", f"{r.ticks:,}", f"{r.kb['before']:.1f}",
                     f"{r.kb['layout2']:.1f}", f"{r.kb['none']:.1f}", f"{r.kb['lz4']:.1f}",
                     f"{r.kb['zstd']:.1f}", f"{r.kb['zstd'] / r.kb['layout2']:.2f}")
        cpu.add_row(f"{r.robots:,}", f"{r.ms['layout2']:.2f}", f"{r.ms['none']:.2f}",
                    f"{r.ms['lz4']:.2f}",
                    f"{r.ms['zstd']:.2f}", f"{r.ms['recorder']:.2f}", f"{r.run_ms:.2f}",
                    f"{r.ms['recorder'] / r.run_ms:.2f}")
    return size, cpu


def part_writers(console: Console, work: Path) -> None:
    with console.status("writing 300,000 messages three ways"):
        rows = bench_writers(work)
    table = Table(title="recorder write throughput (same messages)")
    for col in ("writer", "messages", "s", "messages/s", "ratio to baseline"):
        table.add_column(col, justify="right")
    base = rows[0][2] / rows[0][1]
    for name, secs, count in rows:
        table.add_row(name, f"{count:,}", f"{secs:.2f}", f"{count / secs:,.0f}",
                      f"{count / secs / base:.2f}")
    console.print(table)


def part_info(console: Console, work: Path, gigabytes: float) -> None:
    big = work / "big.mcap"
    with console.status(f"generating a {gigabytes:g} GB log"):
        count = generate(big, gigabytes)
    with console.status("timing swarm log info"):
        ours = best_of([sys.executable, "-m", "swarm.cli", "log", "info", str(big)])
        raw = best_of([sys.executable, "-c", "import sys; from mcap.reader import "
                       "make_reader; make_reader(open(sys.argv[1], 'rb')).get_summary()",
                       str(big)])
    t2 = Table(title=f"log info on {big.stat().st_size / 1e9:.2f} GB, {count:,} messages "
                     "(whole command, new process, best of 3)")
    for col in ("command", "s"):
        t2.add_column(col, justify="right")
    t2.add_row("swarm log info", f"{ours:.3f}")
    t2.add_row("mcap summary read alone (baseline)", f"{raw:.3f}")
    t2.add_row("ratio", f"{ours / raw:.2f}")
    console.print(t2)


def part_tui(console: Console, work: Path) -> None:
    from mcap.reader import make_reader

    with console.status("recording a long run"):
        long_log = million_message_log(work)
    with console.status("timing the terminal UI"):
        opened, step, count = time_tui(long_log)
        t0 = time.perf_counter()
        with open(long_log, "rb") as fh:
            make_reader(fh).get_summary()
        summary_s = time.perf_counter() - t0
    t3 = Table(title=f"swarm log view on {count:,} messages "
                     f"({long_log.stat().st_size / 1e6:.0f} MB), headless")
    for col in ("figure", "s"):
        t3.add_column(col, justify="right")
    t3.add_row("open to first render", f"{opened:.3f}")
    t3.add_row("one scrub step (→), mean of 20", f"{step:.4f}")
    t3.add_row("summary read alone (baseline)", f"{summary_s:.3f}")
    console.print(t3)


def part_ticks(console: Console, work: Path, robots: list[int], sim_s: float) -> None:
    rows = []
    for n in robots:
        with console.status(f"a tick's bytes and CPU at {n:,} robots"):
            rows.append(measure_ticks(work, n, sim_s))
    for table in tick_tables(rows, sim_s):
        console.print(table)


PARTS = ("writers", "info", "tui", "ticks")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gigabytes", type=float, default=1.0)
    parser.add_argument("--robots", default="16,128,1000",
                        help="sizes of the tick measure (robots, the leader included)")
    parser.add_argument("--sim-s", type=float, default=10.0,
                        help="simulated seconds of each run of the tick measure")
    parser.add_argument("--only", default=",".join(PARTS),
                        help=f"which measures, of {','.join(PARTS)}")
    args = parser.parse_args()
    only = args.only.split(",")
    if not set(only) <= set(PARTS):
        parser.error(f"--only: want some of {','.join(PARTS)}")
    console = Console()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        if "writers" in only:
            part_writers(console, work)
        if "info" in only:
            part_info(console, work, args.gigabytes)
        if "tui" in only:
            part_tui(console, work)
        if "ticks" in only:
            part_ticks(console, work, [int(v) for v in args.robots.split(",")], args.sim_s)


if __name__ == "__main__":
    main()
