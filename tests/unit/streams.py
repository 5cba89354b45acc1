"""The behaviour fixture: digests of the in-process runs' message streams.

``tests/fixtures/streams.json`` was recorded from main before the layering
refactor (issue 13) and must not change unless behaviour is meant to change:
for each case, the SHA-256 of every message the run logs (key leaf and payload
bytes, in order), of the pose stream alone (``clock`` and ``notes``), and of
every message but ``event/done`` (whose payload gained the transient metrics,
issue 11; the other digests were unchanged by it). Regenerate deliberately with
``python -m tests.unit.streams``. It was recorded again once for the log's
layout 2 (one ``notes`` and one ``cmds`` record a tick instead of a message per
robot, swarm/logs/layout.py); :class:`PoseRecords` digests every robot's pose of
every tick whatever the layout, and the test holds it to what main gave before
that change, so the poses themselves did not move a bit.

A clock is digested in the layout it had when the fixture was recorded (its
poses as a map id → [x, y, θ], re-encoded from what the packed clock holds:
:func:`clock_as_recorded`), so the fixture pins the poses and ticks a clock
carries, bit for bit, not the layout that carries them.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "tests" / "fixtures" / "streams.json"

SCHEDULED_JOIN = """
[[events]]
at = 12.0
join = { id = "late", start = [-2.5, 3.5, 0.0], d = 2.5, phi = -0.5236 }
"""

#: (case name, config file, fault overrides, extra TOML appended)
CASES: list[tuple[str, str, dict[str, float], str]] = [
    *[(f"exp{i}", f"exp{i}", {}, "") for i in range(1, 8)],
    ("exp7-faults", "exp7", {"latency": 0.1, "jitter": 0.02, "dropout": 0.2, "seed": 3}, ""),
    ("exp3-scheduled-join", "exp3", {}, SCHEDULED_JOIN),
]


def clock_as_recorded(data: bytes) -> bytes:
    """A clock's bytes in the layout of the fixture's recording: ``codec.decode``
    gives its poses as that map, and msgpack packs it as ``codec.encode`` did."""
    import msgpack

    from swarm.bus.codec import decode

    packed: bytes = msgpack.packb(decode(data), use_bin_type=True)
    return packed


class PoseRecords:
    """Every robot's pose record of every tick, digested whatever the log's layout:
    (tick, t, robot, x, y, θ, its notes sorted) from ``pose/<robot>`` (layout 1, per
    robot), ``poses`` (layout 1, per tick) or the clock and ``notes`` (layout 2)."""

    def __init__(self) -> None:
        self.sha = hashlib.sha256()
        self.count = 0
        self._clock: dict[str, object] = {}

    def feed(self, leaf: str, data: bytes) -> None:
        from swarm.bus.codec import decode

        if leaf == "clock":
            self._clock = decode(data)
        elif leaf.startswith("pose/"):
            msg = decode(data)
            self._add(msg["tick"], msg["t"], leaf[5:], msg)
        elif leaf == "poses":
            msg = decode(data)
            for robot, body in msg["robots"].items():
                self._add(msg["tick"], msg["t"], robot, body)
        elif leaf == "notes":
            msg, clock = decode(data), self._clock
            assert clock["tick"] == msg["tick"], "a notes record without its clock"
            for robot, (x, y, theta) in clock["poses"].items():  # type: ignore[attr-defined]
                self._add(msg["tick"], msg["t"], robot,
                          {"x": x, "y": y, "theta": theta, **msg["notes"].get(robot, {})})

    def _add(self, tick: int, t: float, robot: str, body: dict[str, object]) -> None:
        import msgpack

        notes = sorted((k, v) for k, v in body.items() if k not in ("_v", "tick", "t", "x",
                                                                     "y", "theta"))
        self.sha.update(msgpack.packb([tick, t, robot, body["x"], body["y"], body["theta"],
                                       notes], use_bin_type=True))
        self.count += 1


def case_streams(config: str, overrides: dict[str, float], extra: str) -> dict[str, object]:
    """Run one case in-process and digest what it logs (``pose_records`` aside: the
    count and digest of :class:`PoseRecords`)."""
    import tomllib

    from swarm.config import parse_config, to_scenario, with_fault_overrides
    from swarm.runner.inprocess import run_in_process

    path = ROOT / "configs" / f"{config}.toml"
    cfg = parse_config(tomllib.loads(path.read_text() + extra), str(path))
    cfg = cfg.model_copy(update={"name": config})
    cfg = with_fault_overrides(cfg, **overrides)  # type: ignore[arg-type]
    everything, poses, but_done = hashlib.sha256(), hashlib.sha256(), hashlib.sha256()
    count = [0]
    records = PoseRecords()

    def sink(leaf: str, _t: float, data: bytes) -> None:
        count[0] += 1
        hashes = [everything]
        records.feed(leaf, data)
        if leaf == "clock":
            data = clock_as_recorded(data)
        if leaf in ("clock", "notes"):
            hashes.append(poses)
        if leaf != "event/done":
            hashes.append(but_done)
        for h in hashes:
            h.update(leaf.encode() + b"\0" + len(data).to_bytes(4, "little") + data)

    outcome = run_in_process(to_scenario(cfg), cfg.sim.seed, keep_trajectory=False, sink=sink)
    return {"ticks": outcome.ticks, "messages": count[0], "completed": outcome.completed,
            "all_sha256": everything.hexdigest(), "poses_sha256": poses.hexdigest(),
            "all_but_done_sha256": but_done.hexdigest(),
            "pose_records": [records.count, records.sha.hexdigest()]}


def record() -> None:
    data = {}
    for name, cfg, ov, extra in CASES:
        data[name] = case_streams(cfg, ov, extra)
        data[name].pop("pose_records")  # held by the test to main's, not recorded
    FIXTURE.write_text(json.dumps(data, indent=2) + "\n")


if __name__ == "__main__":
    record()
    sys.stdout.write(FIXTURE.read_text())
