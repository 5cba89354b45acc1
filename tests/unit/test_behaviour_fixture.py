"""Behaviour unchanged: every case's message stream equals the recorded fixture.

The fixture was recorded before the layering refactor (and again for the log's
layout 2); the distributed runs are held equal to the in-process run by the
integration tests, so this pins both.
"""

from __future__ import annotations

import json

import pytest

from tests.unit.streams import CASES, FIXTURE, case_streams

RECORDED = json.loads(FIXTURE.read_text())

#: Every robot's pose of every tick (tests.unit.streams.PoseRecords: count, SHA-256),
#: as main at 5bf577c logged them (per robot: pose/<robot>), before the log was laid
#: out per tick at every size. A change of the log's layout must leave these as they
#: are: they are the poses, bit for bit, not the records that carry them.
POSE_RECORDS = {
    "exp1": [1954, "955b7c9323eed08f3639c519a27a723b478b4da68debf62e2ec37463d18dc769"],
    "exp2": [1994, "ebbb562699d0f68093e4d402254d2628201ba61f89aa267e0d1ccea964bbb43d"],
    "exp3": [3051, "a7858f0a046e4af3f0c5f7d13e69ca556001e025636e4ffcab002031a5a336c1"],
    "exp4": [3012, "95cc90c7d0bd84cdf3b892101635659d4b226930b18021bf25b4bd6dd9da23b3"],
    "exp5": [4280, "efe7ffcf4976f849094e6dbdb0b3eda64077a2cd1c3a3ddf4a72590cb7af4a0f"],
    "exp6": [5090, "534eec0576809238c29c79d427333685c6296b5994d37049f84e95cc68ac9006"],
    "exp7": [5260, "1a1c45ae88a0e51787d15249c118bc8bb911fc6b9cecd641d2f0fb5d39842ee7"],
    "exp7-faults": [5015, "1c2d088d344976288a79899f079e690e93c3e1277314b294dbdd9d65bbd70ced"],
    "exp3-scheduled-join": [3940,
                            "b76b879f21b34f594176f6fc1ca4d025ae6b9afd06ca2d5c1a4dd99a64b0a343"],
}


@pytest.mark.parametrize(("name", "config", "overrides", "extra"), CASES,
                         ids=[c[0] for c in CASES])
def test_stream_equals_the_recorded_one(name, config, overrides, extra):
    got = case_streams(config, overrides, extra)
    assert got.pop("pose_records") == POSE_RECORDS[name]
    assert got == RECORDED[name]


def test_the_fixture_covers_every_case_and_they_differ():
    assert sorted(RECORDED) == sorted(c[0] for c in CASES) == sorted(POSE_RECORDS)
    assert len({v["poses_sha256"] for v in RECORDED.values()}) == len(CASES)
    assert len({v[1] for v in POSE_RECORDS.values()}) == len(CASES)
