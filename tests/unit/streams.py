"""The behaviour fixture: digests of the in-process runs' message streams.

``tests/fixtures/streams.json`` was recorded from main before the layering
refactor (issue 13) and must not change unless behaviour is meant to change:
for each case, the SHA-256 of every message the run logs (key leaf and payload
bytes, in order), of the pose stream alone, and of every message but
``event/done`` and the snapshots (``state/*``). ``event/done`` gained the
transient metrics (issue 11) and the counts of what world put on each key (issue
32), and the snapshots came with issue 32: neither changed the other digests. The
snapshots have a digest of their own, and ``done`` one without its counts
(``done_but_counts_sha256``, which the counts left as it was). Regenerate
deliberately with ``python -m tests.unit.streams``.

The log's layout 2 (the clock, one ``notes`` and one ``cmds`` record a tick
instead of a message per robot, swarm/logs/layout.py) changed ``messages``,
``all_sha256`` and ``all_but_done_sha256``, and nothing else: the pose stream is
digested as the per-robot log of layout 1 held it (each tick's ``pose/<robot>``
in the clock's order, then the clock: :class:`PoseStream` rebuilds them from the
clock and ``notes``, byte for byte), so ``poses_sha256`` is the value it had
before layout 2, bit for bit.

A clock is digested in the layout it had when the fixture was recorded (its
poses as a map id → [x, y, θ], re-encoded from what the packed clock holds:
:func:`clock_as_recorded`), so the fixture pins the poses and ticks a clock
carries, bit for bit, not the layout that carries them.

The snapshots' layout 2 (world's ``joiners``: the robots added by hand and its rules
for them, empty in a run without hand joins, as every case here is;
``swarm.model.joiners``) changed ``states_sha256`` and ``all_sha256``, and nothing
else (checked for every case before the fixture was recorded again).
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

#: Actuator noise and a differential drive (for a swarm large enough for world to step
#: every robot at once: above 40).
NOISY_DRIVE = """
[noise]
v_sigma_mps = 0.01
omega_sigma_radps = 0.02

[robot]
wheel_base_m = 0.3
max_wheel_speed_mps = 0.5
"""

#: (case name, config file, fault overrides and ``sim_s``, the run's length if not the
#: config's, extra TOML appended)
CASES: list[tuple[str, str, dict[str, float], str]] = [
    *[(f"exp{i}", f"exp{i}", {}, "") for i in range(1, 8)],
    ("exp7-faults", "exp7", {"latency": 0.1, "jitter": 0.02, "dropout": 0.2, "seed": 3}, ""),
    ("exp3-scheduled-join", "exp3", {}, SCHEDULED_JOIN),
    # recorded from main before the vectorised step (issue 34): 129 robots, stepped as
    # arrays in-process, their first 20 s; and 8 s with faults, actuator noise and a
    # drive (the pose noise of 128 followers, each seeing 129 noisy poses, would take
    # half a minute)
    ("swarm128-20s", "swarm128", {"sim_s": 20.0}, ""),
    ("swarm128-faults-noise-drive", "swarm128", {"latency": 0.1, "jitter": 0.02,
                                                 "dropout": 0.2, "seed": 3, "sim_s": 8.0},
     NOISY_DRIVE),
]


def clock_as_recorded(data: bytes) -> bytes:
    """A clock's bytes in the layout of the fixture's recording: ``codec.decode``
    gives its poses as that map, and msgpack packs it as ``codec.encode`` did."""
    import msgpack

    from swarm.bus.codec import decode

    packed: bytes = msgpack.packb(decode(data), use_bin_type=True)
    return packed


def case_streams(config: str, overrides: dict[str, float], extra: str) -> dict[str, object]:
    """Run one case in-process and digest what it would put on the bus."""
    import tomllib

    from swarm.config import parse_config, to_scenario, with_fault_overrides
    from swarm.runner.inprocess import run_in_process

    path = ROOT / "configs" / f"{config}.toml"
    cfg = parse_config(tomllib.loads(path.read_text() + extra), str(path))
    cfg = cfg.model_copy(update={"name": config})
    overrides = dict(overrides)
    sim_s = overrides.pop("sim_s", None)
    cfg = with_fault_overrides(cfg, **overrides)  # type: ignore[arg-type]
    if sim_s is not None:
        cfg = cfg.model_copy(update={"sim": cfg.sim.model_copy(update={"max_time_s": sim_s})})
    everything, poses, but_done = hashlib.sha256(), hashlib.sha256(), hashlib.sha256()
    states, done = hashlib.sha256(), hashlib.sha256()
    count = [0]
    pose_stream = PoseStream(poses)

    def sink(leaf: str, _t: float, data: bytes) -> None:
        count[0] += 1
        hashes = [everything]
        pose_stream.feed(leaf, data)
        if leaf == "clock":
            data = clock_as_recorded(data)
        if leaf.startswith("state/"):
            hashes.append(states)
        elif leaf == "event/done":
            digest(done, leaf, done_but_counts(data))
        else:
            hashes.append(but_done)
        for h in hashes:
            digest(h, leaf, data)

    outcome = run_in_process(to_scenario(cfg), cfg.sim.seed, keep_trajectory=False, sink=sink)
    return {"ticks": outcome.ticks, "messages": count[0], "completed": outcome.completed,
            "all_sha256": everything.hexdigest(), "poses_sha256": poses.hexdigest(),
            "all_but_done_sha256": but_done.hexdigest(),
            "done_but_counts_sha256": done.hexdigest(), "states_sha256": states.hexdigest()}


class PoseStream:
    """The pose stream of a log of layout 2 digested as that of layout 1 per robot: at
    each tick's ``notes``, every robot's ``pose/<robot>`` message (its position from
    the tick's clock, its note from ``notes``: :func:`~swarm.bus.codec.pose_msg_of_body`)
    in the clock's order, then the clock as recorded."""

    def __init__(self, h: hashlib._Hash) -> None:
        self.h = h
        self._clock = b""

    def feed(self, leaf: str, data: bytes) -> None:
        from swarm.bus.codec import decode, pose_msg_of_body
        from swarm.logs.layout import pose_entries

        if leaf == "clock":
            self._clock = data
        elif leaf == "notes":
            clock, notes = decode(self._clock), decode(data)
            assert clock["tick"] == notes["tick"], "a notes record without its clock"
            for robot, body in pose_entries(clock, notes):
                digest(self.h, f"pose/{robot}", pose_msg_of_body(notes["tick"], notes["t"],
                                                                 body))
            digest(self.h, "clock", clock_as_recorded(self._clock))


def digest(h: hashlib._Hash, leaf: str, data: bytes) -> None:
    h.update(leaf.encode() + b"\0" + len(data).to_bytes(4, "little") + data)


def done_but_counts(data: bytes) -> bytes:
    """``event/done``'s bytes without its ``counts``, as the codec packs the rest."""
    import msgpack

    from swarm.bus.codec import decode

    body = decode(data)
    body.pop("counts", None)
    packed: bytes = msgpack.packb(body, use_bin_type=True)
    return packed


def record() -> None:
    data = {name: case_streams(cfg, ov, extra) for name, cfg, ov, extra in CASES}
    FIXTURE.write_text(json.dumps(data, indent=2) + "\n")


if __name__ == "__main__":
    record()
    sys.stdout.write(FIXTURE.read_text())
