"""Behaviour unchanged: every case's message stream equals the recorded fixture.

The fixture was recorded before the layering refactor (and again for the log's
layout 2, its poses as they were); the distributed runs are
held equal to the in-process run by the integration tests, so this pins both.
"""

from __future__ import annotations

import json

import pytest

from tests.unit.streams import CASES, FIXTURE, case_streams

RECORDED = json.loads(FIXTURE.read_text())

#: Every case's pose stream as main logged it before the log's layout 2 (per robot:
#: pose/<robot>, then the clock; tests.unit.streams.PoseStream rebuilds it from the
#: clock and notes). A change of the log's layout leaves these as they are: they are
#: the poses, bit for bit, not the records that carry them.
POSES_BEFORE_LAYOUT_2 = {
    "exp1": "6927cac728de3487227e7bf41d94b11818960d0758c56e0ccb9b07ddc51fce8a",
    "exp2": "b0972a10c15d2477991537b55269c9ba3238a1478c6160aa3639352541f687f8",
    "exp3": "954ff5711c8526674f07cd02c48a57c1822739d08c11815a519818a37d94b171",
    "exp4": "42e526bc7b796d16ad17f1f70770f4b01374bf48975cc3d0fd82a928129ac7b1",
    "exp5": "24a7427860eac8aa7ed53f0bb5dc9eafcccbdfa39e1491ffd07955d1cf086537",
    "exp6": "25e0a4f44d32791ed4eb78b32acff510168876eb5ad84cc780bceb51e64a808a",
    "exp7": "a0992fb6a8980340953d349921954189b5960a4debd87b589163ccb71d264c44",
    "exp7-faults": "8aa3d6b160df1eaee9d5f84dedd0c2299c0c88af037e733baf7c0c9b3c7b10aa",
    "exp3-scheduled-join": "d31788c7419cf75309ed9e11e8213b23b7e8b2b010c3b249c46f4b21199538ea",
    "swarm128-20s": "940d0de6ca8abf84d8c68e67feddbfa638ac70d32a30c125970022843b1bcbfc",
    "swarm128-faults-noise-drive":
        "395ed020e0483d53a61d2383453c858b04c8b424a461cb26152baf3c50f62d38",
}


@pytest.mark.parametrize(("name", "config", "overrides", "extra"), CASES,
                         ids=[c[0] for c in CASES])
def test_stream_equals_the_recorded_one(name, config, overrides, extra):
    got = case_streams(config, overrides, extra)
    assert got["poses_sha256"] == POSES_BEFORE_LAYOUT_2[name]
    assert got == RECORDED[name]


def test_the_fixture_covers_every_case_and_they_differ():
    assert sorted(RECORDED) == sorted(c[0] for c in CASES) == sorted(POSES_BEFORE_LAYOUT_2)
    assert len({v["poses_sha256"] for v in RECORDED.values()}) == len(CASES)
