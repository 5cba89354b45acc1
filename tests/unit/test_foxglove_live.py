"""The live view's pieces: options, the viewer's place in a launch, the errors channel."""

import json
from pathlib import Path

import jsonschema
import pytest

from swarm.bus.codec import clock_msg, decode
from swarm.config import ConfigError, config_toml, load_config, to_scenario
from swarm.logs import foxglove as fg
from swarm.logs.mirror import FoxgloveMirror
from swarm.model.formation import robot_errors
from swarm.nodes.main import ROLES
from swarm.nodes.world import ROLES as WORLD_ROLES
from swarm.runner.options import parse_foxglove
from swarm.runner.supervisor import Swarm
from tests.conftest import CONFIGS


@pytest.mark.parametrize(("text", "want"), [
    ("8765", ("127.0.0.1", 8765)), ("0.0.0.0:9000", ("0.0.0.0", 9000)),
    ("[::1]:8765", ("::1", 8765)), (":8000", ("127.0.0.1", 8000))])
def test_foxglove_address(text, want):
    assert parse_foxglove(text) == want


@pytest.mark.parametrize("text", ["", "host", "host:0", "1:70000", "x:-1"])
def test_foxglove_address_refused(text):
    with pytest.raises(ConfigError, match="--foxglove"):
        parse_foxglove(text)


def test_world_does_not_wait_for_the_viewer(tmp_path, monkeypatch):
    """The viewer is started but no token of it is expected: it is off the lockstep.
    It declares none either, and world's known roles stay without it (a viewer's
    token would be refused and counted)."""
    swarm = Swarm("r", "tcp/127.0.0.1:7447", Path("c.toml"), tmp_path, 1, None)
    spawned = {}
    monkeypatch.setattr(swarm, "spawn", lambda name, opts: spawned.__setitem__(name, opts))
    swarm.start_all(["leader", "f1"], True, ("127.0.0.1", 9876))
    viewer, world = spawned["viewer"], spawned["world"]
    assert (viewer.role, viewer.foxglove_host, viewer.foxglove_port) == ("viewer",
                                                                         "127.0.0.1", 9876)
    assert sorted(world.expect) == ["follower/f1", "leader/leader", "recorder/recorder"]
    assert "viewer" in ROLES and "viewer" not in WORLD_ROLES
    source = (Path(__file__).parents[2] / "swarm" / "nodes" / "viewer.py").read_text()
    assert "announce(" not in source
    spawned.clear()
    swarm.start_all(["leader"], False)
    assert set(spawned) == {"world", "planner", "leader"}  # no viewer unless asked


def test_errors_channel_is_the_papers_metric_and_matches_its_schema():
    cfg = load_config(CONFIGS / "exp7.toml")
    sc = to_scenario(cfg)
    mirror = FoxgloveMirror.from_text(config_toml(cfg))
    poses = {"leader": (3.0, 4.0, 0.5), "f1": (1.0, 2.0, 0.1), "f2": (2.0, 3.0, -0.2),
             "f3": (0.0, 0.0, 0.0), "f4": (5.0, 1.0, 3.0)}
    msg = decode(clock_msg(60, 3.0, poses))
    out = mirror.errors(["clock"], 3.0, msg)
    want = robot_errors(sc.leader_goal, poses, sc.slot_map())
    assert [topic for topic, _, _ in out] == [f"/swarm/errors/{r}" for r in want]
    schema = fg.SCHEMAS["swarm.RobotErrors"]
    assert schema["title"] == "swarm.RobotErrors"
    for topic, name, data in out:
        body = json.loads(data)
        jsonschema.validate(body, schema)
        assert name == "swarm.RobotErrors" and topic.endswith(body["robot"])
        assert (body["distance_error_m"], body["angle_error_rad"]) == want[body["robot"]]
    assert mirror.errors(["notes"], 3.0, msg) == []
    topics = [topic for topic, _, _ in mirror.convert(["clock"], 3.0, msg)]
    assert topics == [f"/foxglove/pose/{r}" for r in poses] + ["/foxglove/scene"]  # tick 60


@pytest.mark.parametrize(("followers", "per_robot"), [(63, True), (64, False)])
def test_per_robot_channels_only_up_to_64_robots(followers, per_robot):
    """Up to 64 robots a pose and an errors channel per robot and the scene every 10
    ticks; beyond, the scene only, every 20 ticks (it carries every robot)."""
    import tomli_w

    from swarm.logs.mirror import PER_ROBOT_CHANNELS_MAX
    from swarm.runner.scenarios import grid_scenario

    mirror = FoxgloveMirror.from_text(tomli_w.dumps(grid_scenario(followers)))
    assert (1 + followers <= PER_ROBOT_CHANNELS_MAX) == per_robot
    assert mirror.scene_every == (10 if per_robot else 20)
    cfg_poses = {"leader": (0.0, 0.0, 0.0), **{f"f{i + 1}": (-1.0 - i, 0.0, 0.0)
                                                for i in range(followers)}}
    clock = decode(clock_msg(0, 0.0, cfg_poses))
    errors = mirror.errors(["clock"], 0.0, clock)
    out = mirror.convert(["clock"], 0.0, clock)
    assert bool(errors) == per_robot
    poses = [data for topic, _, data in out if topic.startswith("/foxglove/pose/")]
    assert len(poses) == (1 + followers if per_robot else 0)
    if per_robot:
        assert json.loads(poses[1])["pose"]["position"] == {"x": -1.0, "y": 0.0, "z": 0.0}
    scene = [data for topic, _, data in out if topic == "/foxglove/scene"]
    robots = next(e for e in json.loads(scene[0])["entities"] if e["id"] == "robots")
    assert len(robots["cylinders"]) == 1 + followers  # the robots are there
    tick = mirror.scene_every - 1
    later = decode(clock_msg(tick, 0.05 * tick, cfg_poses))
    assert "/foxglove/scene" not in [topic for topic, _, _ in mirror.convert(["clock"],
                                                                           later["t"], later)]
