"""Log benchmark: recorder write throughput and `swarm log info` on a 1 GB log.

    python tools/bench/bench_logs.py [--gigabytes 1.0]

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
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from mcap.writer import CompressionType, Writer  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from swarm.bus.codec import pose_msg  # noqa: E402
from swarm.logs.writer import Recording, RunLogWriter  # noqa: E402

N = 300_000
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gigabytes", type=float, default=1.0)
    args = parser.parse_args()
    console = Console()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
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

        big = work / "big.mcap"
        with console.status(f"generating a {args.gigabytes:g} GB log"):
            count = generate(big, args.gigabytes)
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

        with console.status("recording a run of over a million messages"):
            long_log = million_message_log(work)
        with console.status("timing the terminal UI"):
            opened, step, count = time_tui(long_log)
            t0 = time.perf_counter()
            from mcap.reader import make_reader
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


if __name__ == "__main__":
    main()
