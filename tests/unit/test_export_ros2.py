"""``swarm log export --format ros2``: a rosbag2 folder read back two ways and checked
against the source log (read with plain mcap and msgpack, tests/unit/runlogs.py).

The bag is written with rosbags; rosbags' own ``AnyReader`` reads the folder as ROS 2
tools would (``metadata.yaml``, then the storage file), and, as a reader that shares
no code with the writer, the storage file is opened with the plain ``mcap`` library
and every message decoded by ``mcap_ros2`` from the schema text the file carries."""

from __future__ import annotations

import math
import sys
from collections import defaultdict
from pathlib import Path

import msgpack
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from swarm.cli import main
from swarm.config import parse_config
from swarm.logs.export import ros2
from tests.unit.runlogs import LAYOUTS, exp7_doc, source_rows, write_log

TYPES = {"/tf": "tf2_msgs/msg/TFMessage", "/obstacles": "visualization_msgs/msg/MarkerArray",
         "/leader/plan": "nav_msgs/msg/Path"}
ROBOTS = ("leader", "f1", "f2", "f3", "f4", "late")


def _holes(leaf: str, t: float) -> bool:
    return leaf in ("cmd/f1", "cmds") and 0.5 <= t < 1.0


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    """exp7 for 3 s (a joiner at 1 s, some commands left out), logged in every layout,
    and each log's bag: {layout: (log, bag folder)}."""
    base = tmp_path_factory.mktemp("ros2")
    out = {}
    for layout in LAYOUTS:
        doc = exp7_doc(3.0, per_tick=layout == "per_tick", dropout=0.2, latency_s=0.1)
        log = write_log(base / f"{layout}.mcap", doc, drop=_holes, layout=layout)
        bag = base / f"{layout}_bag"
        assert main(["log", "export", str(log), "--format", "ros2", "-o", str(bag)]) == 0
        out[layout] = (log, bag)
    return out


def expected_types() -> dict[str, str]:
    return {**TYPES, **{f"/{r}/pose": "geometry_msgs/msg/PoseStamped" for r in ROBOTS},
            **{f"/{r}/cmd_vel": "geometry_msgs/msg/Twist" for r in ROBOTS}}


def read_any(bag: Path) -> tuple[dict[str, str], dict[str, list[tuple[int, object]]]]:
    """rosbags' reader: topic -> type, topic -> [(bag time ns, message)]."""
    types, msgs = {}, defaultdict(list)
    with AnyReader([bag]) as reader:
        for conn in reader.connections:
            types[conn.topic] = conn.msgtype
        for conn, t_ns, raw in reader.messages():
            msgs[conn.topic].append((t_ns, reader.deserialize(raw, conn.msgtype)))
    return types, msgs


def read_mcap(bag: Path):
    """The storage file with plain mcap + mcap_ros2: header, schemas, topic -> messages."""
    (storage,) = bag.glob("*.mcap")
    msgs = defaultdict(list)
    with open(storage, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        header, summary = reader.get_header(), reader.get_summary()
        for schema, ch, m, decoded in reader.iter_decoded_messages():
            assert (schema.encoding, ch.message_encoding) == ("ros2msg", "cdr")
            msgs[ch.topic].append((m.log_time, schema.name, decoded))
    return header, {s.name for s in summary.schemas.values()}, msgs


def ns(t_s: float) -> int:
    return round(t_s * 1e9)


@pytest.mark.parametrize("layout", LAYOUTS)
def test_rosbags_reads_every_pose_command_and_frame_of_the_log(bags, layout):
    log, bag = bags[layout]
    clocks, commands = source_rows(log)
    types, msgs = read_any(bag)
    assert types == expected_types()
    assert [t for t, _ in msgs["/tf"]] == [ns(t) for _, t, _ in clocks]
    for (_tick, t, poses), (_, tf) in zip(clocks, msgs["/tf"], strict=True):
        assert [x.child_frame_id for x in tf.transforms] == [f"{r}/base_link" for r in poses]
        for x, (robot, (px, py, theta)) in zip(tf.transforms, poses.items(), strict=True):
            assert x.header.frame_id == "world"
            assert (x.header.stamp.sec, x.header.stamp.nanosec) == divmod(ns(t), 10**9)
            assert (x.transform.translation.x, x.transform.translation.y) == (px, py), robot
            q = x.transform.rotation
            assert 2 * math.atan2(q.z, q.w) == pytest.approx(theta, abs=1e-12)
    for robot in ROBOTS:
        want = [(ns(t), poses[robot]) for _, t, poses in clocks if robot in poses]
        got = msgs[f"/{robot}/pose"]
        assert [t for t, _ in got] == [t for t, _ in want]
        for (t_ns, m), (_, (px, py, theta)) in zip(got, want, strict=True):
            assert m.header.frame_id == "world"
            assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == t_ns
            assert (m.pose.position.x, m.pose.position.y, m.pose.position.z) == (px, py, 0.0)
            assert 2 * math.atan2(m.pose.orientation.z, m.pose.orientation.w) == \
                pytest.approx(theta, abs=1e-12)
        sent = [(ns(t), commands[(robot, tick)]) for tick, t, poses in clocks
                if robot in poses and (robot, tick) in commands]
        assert [(t, (m.linear.x, m.angular.z)) for t, m in msgs[f"/{robot}/cmd_vel"]] == sent
    holes = 10 if layout == "per_robot" else 50  # f1's / everyone's, 0.5 ≤ t < 1 s
    cmd_count = sum(len(msgs[f"/{r}/cmd_vel"]) for r in ROBOTS)
    assert cmd_count == sum(len(p) for _, _, p in clocks) - holes


def test_the_plan_and_the_obstacles_come_once_at_the_start_latched(bags):
    log, bag = bags["layout3"]
    _, msgs = read_any(bag)
    with open(log, "rb") as fh:
        (path_msg,) = [msgpack.unpackb(m.data) for _, ch, m in make_reader(fh).iter_messages()
                       if ch.topic.endswith("/path/leader")]
    ((t_ns, plan),) = msgs["/leader/plan"]
    assert t_ns == 0 and plan.header.frame_id == "world"
    assert [[p.pose.position.x, p.pose.position.y] for p in plan.poses] == path_msg["points"]
    ((t_ns, markers),) = msgs["/obstacles"]
    cfg = parse_config(exp7_doc(), "x")
    assert t_ns == 0 and len(markers.markers) == len(cfg.world.obstacles) == 2
    for marker, (ox, oy) in zip(markers.markers, cfg.world.obstacles, strict=True):
        assert (marker.type, marker.action, marker.header.frame_id) == (1, 0, "world")  # CUBE
        assert (marker.pose.position.x, marker.pose.position.y) == (ox, oy)
        assert (marker.scale.x, marker.scale.y, marker.scale.z) == (1.0, 1.0, 1.0)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
           for t in meta["topics_with_message_count"]}
    for topic in ("/obstacles", "/leader/plan"):
        (profile,) = yaml.safe_load(qos[topic])
        assert (profile["durability"], profile["reliability"], profile["depth"]) == (1, 1, 1)
    assert qos["/f1/pose"] == ""  # the player's default


def test_metadata_yaml_is_a_rosbag2_folders_with_the_runs_identity(bags):
    log, bag = bags["per_tick"]
    clocks, _ = source_rows(log)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert (meta["version"], meta["storage_identifier"]) == (8, "mcap")
    assert meta["relative_file_paths"] == [f"{bag.name}.mcap"]
    assert (bag / meta["relative_file_paths"][0]).is_file()
    assert sorted(p.name for p in bag.iterdir()) == sorted(["metadata.yaml", f"{bag.name}.mcap"])
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta["topics_with_message_count"]}
    assert counts["/tf"] == len(clocks) == 61 and counts["/late/pose"] == 41
    assert meta["message_count"] == sum(counts.values())
    assert meta["duration"]["nanoseconds"] == ns(clocks[-1][1]) == 3 * 10**9
    assert meta["starting_time"]["nanoseconds_since_epoch"] == 0
    custom = meta["custom_data"]
    assert custom["swarm.run"] == "test-1-abcdef" and custom["swarm.seed"] == "0"
    assert "per_robot_max = 0" in custom["swarm.config"]


@pytest.mark.parametrize("layout", LAYOUTS)
def test_the_storage_file_is_plain_mcap_of_ros2_types_and_decodes_alike(bags, layout):
    log, bag = bags[layout]
    clocks, commands = source_rows(log)
    header, schemas, msgs = read_mcap(bag)
    assert header.profile == "ros2"
    assert schemas == set(expected_types().values())
    assert {topic: {name for _, name, _ in m} for topic, m in msgs.items()} == \
        {topic: {msgtype} for topic, msgtype in expected_types().items()}
    poses = [(t, m.pose.position.x, m.pose.position.y) for t, _, m in msgs["/f2/pose"]]
    assert poses == [(ns(t), p["f2"][0], p["f2"][1]) for _, t, p in clocks]
    twists = [(t, m.linear.x, m.angular.z) for t, _, m in msgs["/f1/cmd_vel"]]
    assert twists == [(ns(t), *commands[("f1", k)]) for k, t, _ in clocks
                      if ("f1", k) in commands]
    tf = [len(m.transforms) for _, _, m in msgs["/tf"]]
    assert tf == [len(p) for _, _, p in clocks]
    ((_, _, markers),) = msgs["/obstacles"]
    assert [(m.pose.position.x, m.pose.position.y, m.type) for m in markers.markers] == \
        [(5.5, 5.5, 1), (5.5, 6.5, 1)]


def test_an_existing_folder_is_replaced_only_with_force_and_only_if_a_bag(
        bags, tmp_path, capsys):
    log = bags["layout3"][0]
    out = tmp_path / "bag"
    out.mkdir()
    (out / "metadata.yaml").write_text("old")
    argv = ["log", "export", str(log), "--format", "ros2", "-o", str(out)]
    assert main(argv) == 2
    assert capsys.readouterr().err.strip() == f"swarm: error: -o: {out} exists; --force " \
                                              "replaces it"
    assert [p.name for p in out.iterdir()] == ["metadata.yaml"]
    assert main([*argv, "--force"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["bag.mcap", "metadata.yaml"]
    assert read_any(out)[0] == expected_types()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]  # no temporary left
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    assert main(["log", "export", str(log), "--format", "ros2", "-o", str(mine),
                 "--force"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"swarm: error: -o: {mine} is not a ROS 2 bag folder (it holds "
                   "'notes.txt'); --force replaces only a bag")
    assert (mine / "notes.txt").read_text() == "keep"


@pytest.mark.parametrize(("where", "expected"), [
    ("{log}", "-o: {log} is the log itself; give a folder"),
    ("{tmp}", "-o: {tmp} holds the log itself; give another folder"),
    ("{tmp}/afile", "-o: {tmp}/afile is a file, not a folder"),
])
def test_an_output_that_cannot_be_is_one_line_and_nothing_changes(
        bags, tmp_path, capsys, where, expected):
    log = tmp_path / "run.mcap"
    log.write_bytes(bags["layout3"][0].read_bytes())
    (tmp_path / "afile").write_text("mine")
    before = sorted(tmp_path.iterdir())
    out = where.format(log=log, tmp=tmp_path)
    assert main(["log", "export", str(log), "--format", "ros2", "-o", out, "--force"]) == 2
    assert capsys.readouterr().err.strip() == \
        "swarm: error: " + expected.format(log=log, tmp=tmp_path)
    assert sorted(tmp_path.iterdir()) == before and (tmp_path / "afile").read_text() == "mine"


def test_a_failed_write_leaves_no_folder(bags, tmp_path, monkeypatch):
    def broken(self, table, obstacles, plans):
        self.put("/obstacles", ros2.MARKERS, 0, ros2.obstacle_markers(0, obstacles))
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(ros2._BagWriter, "write_all", broken)
    with pytest.raises(OSError, match="No space"):
        main(["log", "export", str(bags["layout3"][0]), "--format", "ros2", "-o",
              str(tmp_path / "bag")])
    assert list(tmp_path.iterdir()) == []


def test_the_default_folder_is_beside_the_log(bags, tmp_path):
    log = tmp_path / "run.mcap"
    log.write_bytes(bags["layout3"][0].read_bytes())
    assert main(["log", "export", str(log), "--format", "ros2"]) == 0
    assert (tmp_path / "run_ros2" / "metadata.yaml").is_file()
    assert (tmp_path / "run_ros2" / "run_ros2.mcap").is_file()


def test_without_rosbags_it_is_one_line_naming_the_extra(bags, tmp_path, capsys,
                                                        monkeypatch):
    monkeypatch.setitem(sys.modules, "rosbags", None)
    rc = main(["log", "export", str(bags["layout3"][0]), "--format", "ros2", "-o",
               str(tmp_path / "b")])
    assert rc == 2 and capsys.readouterr().err.strip() == (
        "swarm: error: --format: ros2 needs rosbags: pip install 'swarm[ros2]'")
    assert list(tmp_path.iterdir()) == []


def test_robot_ids_become_ros_names():
    assert ros2.ros_names(["leader", "f1", "_x", "7", "2nd"]) == {
        "leader": "leader", "f1": "f1", "_x": "_x", "7": "robot_7", "2nd": "robot_2nd"}
    with pytest.raises(ValueError, match="robots '7' and 'robot_7' would both be /robot_7"):
        ros2.ros_names(["7", "robot_7"])
