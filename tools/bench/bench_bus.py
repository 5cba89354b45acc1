"""Bus benchmark: the lockstep with real processes, framework against raw zenoh.

    python tools/bench/bench_bus.py [--followers 1,4,16,64] [--ticks 300] [--transport tcp]
                                    [--json bus.json] [--no-exp7]

For each follower count N it runs, in the same session and on the same
machine, (a) ``swarm up`` on the column scenario (leader + N follower
processes, world, planner; no recorder, since the raw script has none) for a
fixed number of ticks, and (b) tools/bench/raw_lockstep.py: a minimal zenoh
script with the same message pattern (per tick a clock carrying every pose, then one
poses message; one command back from each of the N + 1 controllers), no
framework. Both run twice: everything through the router (``--topology star``)
and with world and the controllers linked directly (``--topology direct``, the
default of ``swarm up``; the raw script's world then listens on an endpoint of
its own the same way), on TCP loopback or (``--transport unix``) Unix sockets.
It prints lockstep ticks/s of each, the cost-per-tick ratios framework / raw of
the same topology, and what the direct links gain each. It also measures exp7
end to end at --rate max (start-up included; real-time factor = simulated s /
wall s, with and without the recorder) and the resident memory of one follower
process. ``--json`` also writes the rows (for ``plot_scale.py --bus``); ``--no-exp7``
leaves out exp7 and the memory figure."""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import tomli_w  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from swarm.bus.session import free_tcp_port, open_session  # noqa: E402
from tools.bench.scenarios import column_scenario  # noqa: E402

PY = sys.executable
RAW = str(ROOT / "tools" / "bench" / "raw_lockstep.py")


def framework_rate(n: int, ticks: int, work: Path, transport: str, topology: str) -> float:
    doc = column_scenario(n)
    doc["sim"] = {"max_time_s": ticks * 0.05, "dt": 0.05}
    doc["leader"]["goal"] = [60.5, 0.5, 0.0]  # far: the run ends on time, after `ticks`
    cfg = work / f"column{n}.toml"
    cfg.write_text(tomli_w.dumps(doc))
    out = work / f"out{n}-{transport}-{topology}"
    proc = subprocess.run([PY, "-m", "swarm.cli", "up", str(cfg), "--no-record", "--out",
                           str(out), "--local-transport", transport, "--topology", topology],
                          capture_output=True, text=True, cwd=ROOT, timeout=900)
    result = json.loads((out / "result.json").read_text())
    if result["ticks"] != ticks:
        raise RuntimeError(f"framework run ended at tick {result['ticks']}: {proc.stdout[-500:]}")
    return float(result["lockstep_ticks_per_s"])


def local_endpoint(transport: str, work: Path, name: str) -> str:
    """A fresh endpoint on ``transport`` (a free TCP port, or a socket in ``work``)."""
    return (f"tcp/127.0.0.1:{free_tcp_port()}" if transport == "tcp"
            else f"unixsock-stream/{work}/{name}.sock")


def raw_rate(n: int, ticks: int, transport: str, topology: str, work: Path) -> float:
    endpoint = local_endpoint(transport, work, f"raw{n}-{topology}")
    world_link = ([local_endpoint(transport, work, f"raw{n}-world")]
                  if topology == "direct" else [])
    router = open_session("router", listen=[endpoint])
    try:
        ctrls = [subprocess.Popen([PY, RAW, "ctrl", endpoint, f"r{i}", *world_link])
                 for i in range(n + 1)]
        world = subprocess.run([PY, RAW, "world", endpoint, str(n + 1), str(ticks),
                                *world_link],
                               capture_output=True, text=True, timeout=900)
        for c in ctrls:
            c.wait(30)
        return float(world.stdout.strip())
    finally:
        router.close()


def exp7_end_to_end(work: Path, record: bool) -> tuple[float, float]:
    out = work / f"exp7-{'rec' if record else 'norec'}"
    args = [PY, "-m", "swarm.cli", "up", str(ROOT / "configs" / "exp7.toml"), "--out", str(out)]
    if not record:
        args.append("--no-record")
    t0 = time.monotonic()
    subprocess.run(args, capture_output=True, cwd=ROOT, timeout=300, check=True)
    wall = time.monotonic() - t0
    result = json.loads((out / "result.json").read_text())
    return result["sim_time_s"] / wall, wall


def follower_rss_mb(work: Path) -> float:
    out = work / "rss"
    proc = subprocess.Popen([PY, "-m", "swarm.cli", "up", str(ROOT / "configs" / "exp7.toml"),
                             "--rate", "1", "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, cwd=ROOT)
    try:
        deadline = time.monotonic() + 60
        while not (out / "pids.json").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(5.0)  # in the lockstep for a while
        pid = json.loads((out / "pids.json").read_text())["f1"]
        status = Path(f"/proc/{pid}/status").read_text()
        rss_kb = next(int(line.split()[1]) for line in status.splitlines()
                      if line.startswith("VmHWM:"))
        return rss_kb / 1024
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(30)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--followers", default="1,4,16,64")
    parser.add_argument("--ticks", type=int, default=300)
    parser.add_argument("--transport", choices=("tcp", "unix"), default="tcp",
                        help="how the processes reach the router (and world, direct)")
    parser.add_argument("--json", type=Path, help="also write the rows here")
    parser.add_argument("--no-exp7", action="store_true",
                        help="only the lockstep rows: no exp7 end to end, no memory figure")
    args = parser.parse_args()
    rows: list[dict[str, float]] = []
    console = Console()
    table = Table(title=f"lockstep ticks/s, {args.ticks} ticks, every controller its own "
                        f"process, {args.transport}")
    for col in ("followers", "framework star", "raw star", "framework / raw (star)",
                "framework direct", "raw direct", "framework / raw (direct)",
                "direct gain framework", "direct gain raw"):
        table.add_column(col, justify="right")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        with console.status("measuring") as status:
            for n in (int(x) for x in args.followers.split(",")):
                rates = {}
                for topology in ("star", "direct"):
                    status.update(f"{n} followers: framework, {topology}")
                    fw = framework_rate(n, args.ticks, work, args.transport, topology)
                    status.update(f"{n} followers: raw, {topology}")
                    rates[topology] = (fw, raw_rate(n, args.ticks, args.transport, topology,
                                                    work))
                (fs, rs), (fd, rd) = rates["star"], rates["direct"]
                rows.append({"n": n, "framework_star": fs, "raw_star": rs,
                             "framework_direct": fd, "raw_direct": rd})
                table.add_row(str(n), f"{fs:,.0f}", f"{rs:,.0f}", f"{rs / fs:.2f}×",
                              f"{fd:,.0f}", f"{rd:,.0f}", f"{rd / fd:.2f}×", f"{fd / fs:.2f}×",
                              f"{rd / rs:.2f}×")
            if not args.no_exp7:
                status.update("exp7 end to end")
                rtf_rec, wall_rec = exp7_end_to_end(work, True)
                rtf_norec, wall_norec = exp7_end_to_end(work, False)
                status.update("follower memory")
                rss = follower_rss_mb(work)
        console.print(table)
        if args.json is not None:
            args.json.write_text(json.dumps({"ticks": args.ticks, "transport": args.transport,
                                             "runs": rows}, indent=1))
        if args.no_exp7:
            return
        t2 = Table(title="exp7 at --rate max, start-up included; one follower's memory")
        t2.add_column("figure")
        t2.add_column("value", justify="right")
        t2.add_row("real-time factor, with recorder", f"{rtf_rec:.1f} ({wall_rec:.2f} s wall)")
        t2.add_row("real-time factor, --no-record", f"{rtf_norec:.1f} ({wall_norec:.2f} s wall)")
        t2.add_row("follower peak resident memory (VmHWM)", f"{rss:.1f} MB")
        console.print(t2)


if __name__ == "__main__":
    main()
