"""What a controller pays for a clock: the packed layout against the map of before.

    python tools/bench/bench_messages.py

For 10, 100 and 1000 robots (ids ``leader``, ``f1``..; random finite poses),
best of 7 over enough loops for ≈0.1 s each, µs per clock, both layouts in the
same run:

- ``map``: a clock whose poses are a map id → [x, y, θ] (the layout before the
  poses were packed), decoded with the same checks ``decode_clock`` made of it
  then (``messages._poses``: every value a float, the sum finite, the ids known);
- ``packed``: ``decode_clock`` of today's clock (ids and one bin of float64);
- ``step``: one follower's ``FollowerController.command`` (exp7's f1) over a
  fresh dict of the poses (what the map gave) and over the decoded PoseTable;
- ``clock+step``: the two together, the Python a controller spends a tick.
"""

from __future__ import annotations

import random
import sys
import timeit
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from swarm.bus import messages  # noqa: E402
from swarm.bus.codec import clock_msg, encode  # noqa: E402
from swarm.bus.messages import decode_clock  # noqa: E402
from swarm.config import parse_config, to_scenario  # noqa: E402
from swarm.model.controllers import FollowerController  # noqa: E402


def best_us(fn: object, repeat: int = 7) -> float:
    timer = timeit.Timer(fn)  # type: ignore[arg-type]
    loops, _ = timer.autorange()
    loops = max(1, loops // 2)
    return min(timer.repeat(repeat, loops)) / loops * 1e6


def map_clock(tick: int, t: float, poses: dict[str, tuple[float, float, float]]) -> bytes:
    """The clock of before: poses as a map of three-element arrays."""
    return encode({"tick": tick, "t": t, "poses": {r: list(p) for r, p in poses.items()}})


def decode_map_clock(data: bytes) -> tuple[int, float, dict[str, tuple[float, float, float]]]:
    """What decode_clock checked of a map clock (its fast path)."""
    m = messages._unpack(data, "clock")
    tick = messages._tick(m["tick"], "clock", "tick", None)
    t = messages._time(m["t"], "clock", "t")
    return tick, t, messages._poses(m["poses"], "clock", "poses")


def main() -> None:
    rng = random.Random(1)
    cfg = parse_config(tomllib.loads((ROOT / "configs" / "exp7.toml").read_text()), "exp7")
    print(f"{'robots':>6} {'map':>8} {'packed':>8} {'ratio':>6} {'step map':>9} "
          f"{'step packed':>12} {'ratio':>6} {'clock+step':>11}")
    for n in (10, 100, 1000):
        ids = ["leader"] + [f"f{i}" for i in range(1, n)]
        poses = {r: (rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(-3, 3))
                 for r in ids}
        old, new = map_clock(1234, 61.7, poses), clock_msg(1234, 61.7, poses)
        table = decode_clock(new).poses
        assert table == decode_map_clock(old)[2] == poses
        follower = FollowerController.for_robot(to_scenario(cfg), "f1")
        t_map = best_us(lambda data=old: decode_map_clock(data))
        t_packed = best_us(lambda data=new: decode_clock(data))
        # a fresh poses object each time, as a follower process gets one a tick (the
        # same dict again would measure the grid the in-process run shares)
        s_map = best_us(lambda poses=poses, follower=follower: follower.command(dict(poses)))
        s_packed = best_us(lambda table=table, follower=follower: follower.command(table))
        print(f"{n:>6} {t_map:>7.1f}µ {t_packed:>7.1f}µ {t_map / t_packed:>5.2f}× "
              f"{s_map:>8.1f}µ {s_packed:>11.1f}µ {s_map / s_packed:>5.2f}× "
              f"{(t_map + s_map) / (t_packed + s_packed):>10.2f}×")


if __name__ == "__main__":
    main()
