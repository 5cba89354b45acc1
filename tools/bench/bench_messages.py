"""What validating the clock costs: ``decode_clock`` against the plain ``decode``.

    python tools/bench/bench_messages.py

For 10, 100 and 1000 robots (ids ``leader``, ``f1``..; random finite poses),
best of 7 over enough loops for ≈0.1 s each, prints µs per clock for:

- ``decode``: the plain ``swarm.bus.codec.decode`` (msgpack + version check);
- ``decode+read``: that plus what a controller does with it today (the poses
  as tuples, ``int(tick)``, ``float(t)``), the fair baseline;
- ``decode_clock``: the validating decoder, which returns the same values;
- ``step``: one follower's ``FollowerController.command`` over those poses
  (exp7's follower f1), the least CPU a controller spends on a clock;

and the extra cost over ``decode+read`` as a share of ``decode_clock + step`` (a
harsh proxy: a real lockstep round also pays zenoh, world and the fault layer).
"""

from __future__ import annotations

import random
import sys
import timeit
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from swarm.bus.codec import clock_msg, decode  # noqa: E402
from swarm.bus.messages import decode_clock  # noqa: E402
from swarm.config import parse_config, to_scenario  # noqa: E402
from swarm.model.controllers import FollowerController  # noqa: E402


def best_us(fn: object, repeat: int = 7) -> float:
    timer = timeit.Timer(fn)  # type: ignore[arg-type]
    loops, _ = timer.autorange()
    loops = max(1, loops // 2)
    return min(timer.repeat(repeat, loops)) / loops * 1e6


def read_today(data: bytes) -> tuple[int, float, dict[str, tuple[float, float, float]]]:
    m = decode(data)
    poses = {r: (p[0], p[1], p[2]) for r, p in m["poses"].items()}
    return int(m["tick"]), float(m["t"]), poses


def main() -> None:
    rng = random.Random(1)
    cfg = parse_config(tomllib.loads((ROOT / "configs" / "exp7.toml").read_text()), "exp7")
    print(f"{'robots':>6} {'decode':>9} {'decode+read':>12} {'decode_clock':>13} "
          f"{'ratio':>6} {'step':>9} {'extra/(clock+step)':>19}")
    for n in (10, 100, 1000):
        ids = ["leader"] + [f"f{i}" for i in range(1, n)]
        poses = {r: (rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(-3, 3))
                 for r in ids}
        data = clock_msg(1234, 61.7, poses)
        assert dict(decode_clock(data).poses) == read_today(data)[2]
        follower = FollowerController.for_robot(to_scenario(cfg), "f1")
        plain = best_us(lambda data=data: decode(data))
        today = best_us(lambda data=data: read_today(data))
        checked = best_us(lambda data=data: decode_clock(data))
        # a fresh poses object each time, as a follower process gets one a tick (the
        # same object again would measure the grid the in-process run shares)
        step = best_us(lambda poses=poses, follower=follower: follower.command(dict(poses)))
        share = (checked - today) / (checked + step)
        print(f"{n:>6} {plain:>8.1f}µ {today:>11.1f}µ {checked:>12.1f}µ "
              f"{checked / today:>6.2f} {step:>8.1f}µ {share:>18.1%}")


if __name__ == "__main__":
    main()
