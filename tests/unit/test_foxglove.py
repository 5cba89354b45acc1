"""The Foxglove channels: our JSON against our schemas and against Foxglove's SDK types."""

import math

import foxglove.messages as fm
import jsonschema
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.logs import foxglove as fg


def to_sdk(schema: str, msg: dict):
    """Build Foxglove's own typed message from our JSON: a wrong field name or type raises."""
    def ts(d):
        return fm.Timestamp(sec=d["sec"], nsec=d["nsec"])

    def pose(d):
        return fm.Pose(position=fm.Vector3(**d["position"]),
                       orientation=fm.Quaternion(**d["orientation"]))

    def prim(cls, d, **extra):
        return cls(pose=pose(d["pose"]), size=fm.Vector3(**d["size"]),
                   color=fm.Color(**d["color"]), **extra)

    if schema == "foxglove.PoseInFrame":
        return fm.PoseInFrame(timestamp=ts(msg["timestamp"]), frame_id=msg["frame_id"],
                              pose=pose(msg["pose"]))
    if schema == "foxglove.PosesInFrame":
        return fm.PosesInFrame(timestamp=ts(msg["timestamp"]), frame_id=msg["frame_id"],
                               poses=[pose(p) for p in msg["poses"]])
    if schema == "foxglove.SceneUpdate":
        return fm.SceneUpdate(deletions=[], entities=[fm.SceneEntity(
            timestamp=ts(e["timestamp"]), frame_id=e["frame_id"], id=e["id"],
            frame_locked=e["frame_locked"],
            cubes=[prim(fm.CubePrimitive, c) for c in e["cubes"]],
            spheres=[prim(fm.SpherePrimitive, c) for c in e["spheres"]],
            cylinders=[prim(fm.CylinderPrimitive, c, bottom_scale=c["bottom_scale"],
                            top_scale=c["top_scale"]) for c in e["cylinders"]])
            for e in msg["entities"]])
    if schema == "foxglove.Log":
        levels = {lv.value: lv for lv in (fm.LogLevel.Unknown, fm.LogLevel.Debug,
                                          fm.LogLevel.Info, fm.LogLevel.Warning,
                                          fm.LogLevel.Error, fm.LogLevel.Fatal)}
        return fm.Log(timestamp=ts(msg["timestamp"]), level=levels[msg["level"]],
                      message=msg["message"], name=msg["name"], file=msg["file"],
                      line=msg["line"])
    raise KeyError(schema)


SAMPLES = {
    "foxglove.PoseInFrame": fg.pose_in_frame(12.345, 1.0, 2.0, 0.7),
    "foxglove.PosesInFrame": fg.poses_in_frame(0.0, [[0.5, 0.5], [1.5, 2.5]]),
    "foxglove.SceneUpdate": fg.scene_update(3.0, [[5.5, 5.5]], {"leader": [1, 2, 0.3],
                                                                 "f1": [0, 1, 0]},
                                            {"f1": (0.2, 1.1)}, 0.15),
    "foxglove.Log": fg.log(4.5, fg.LOG_WARNING, "collision a=f1 b=f2"),
}


@pytest.mark.parametrize("schema", sorted(SAMPLES))
def test_messages_match_our_schema_and_foxglove_types(schema):
    msg = SAMPLES[schema]
    jsonschema.validate(msg, fg.SCHEMAS[schema])
    assert to_sdk(schema, msg).encode()  # Foxglove's SDK accepts and encodes it


def test_schema_rejects_a_wrong_field():
    bad = fg.pose_in_frame(0.0, 1.0, 2.0, 0.0)
    bad["pose"]["orientation"].pop("w")
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, fg.SCHEMAS["foxglove.PoseInFrame"])


def test_no_rotation_is_w_one_and_timestamps_split():
    q = fg.pose(0, 0, 0.0)["orientation"]
    assert q == {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    q = fg.pose(0, 0, math.pi)["orientation"]
    assert math.isclose(q["z"], 1.0) and math.isclose(q["w"], 0.0, abs_tol=1e-12)
    assert fg.stamp(12.345) == {"sec": 12, "nsec": 345000000}


@settings(max_examples=300, deadline=None)
@given(t=st.floats(-1.0, 1e6), x=st.one_of(st.floats(), st.integers(-10**6, 10**6)),
       y=st.floats(), theta=st.floats(-1e6, 1e6))
def test_the_fast_pose_json_is_dumps_byte_for_byte(t, x, y, theta):
    # the recorder's one-a-robot-a-tick message: any value, finite or not, int or float
    assert fg.pose_in_frame_json(t, x, y, theta) == fg.dumps(fg.pose_in_frame(t, x, y, theta))


value = st.one_of(st.floats(), st.integers(-10**6, 10**6))
point = st.tuples(value, value)


@settings(max_examples=300, deadline=None)
@given(t=st.floats(-1.0, 1e6), obstacles=st.lists(point.map(list), max_size=4),
       robots=st.dictionaries(st.sampled_from(["leader", "f1", "f2", "late"]),
                              st.tuples(value, value, st.floats(-1e6, 1e6)).map(list)),
       slots=st.dictionaries(st.sampled_from(["f1", "f2", "x"]), point),
       radius=st.one_of(st.floats(0.01, 2.0), st.integers(1, 2)))
def test_the_fast_scene_json_is_dumps_byte_for_byte(t, obstacles, robots, slots, radius):
    # the scene of every tenth clock, at 1,000 robots 2,000 shapes: any value, any kind
    want = fg.dumps(fg.scene_update(t, obstacles, robots, slots, radius))
    assert fg.scene_update_json(t, obstacles, robots, slots, radius) == want
