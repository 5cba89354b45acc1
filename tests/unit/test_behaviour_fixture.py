"""Behaviour unchanged: every case's message stream equals the recorded fixture.

The fixture was recorded before the layering refactor; the distributed runs are
held equal to the in-process run by the integration tests, so this pins both.
"""

from __future__ import annotations

import json

import pytest

from tests.unit.streams import CASES, FIXTURE, case_streams

RECORDED = json.loads(FIXTURE.read_text())


@pytest.mark.parametrize(("name", "config", "overrides", "extra"), CASES,
                         ids=[c[0] for c in CASES])
def test_stream_equals_the_recorded_one(name, config, overrides, extra):
    assert case_streams(config, overrides, extra) == RECORDED[name]


def test_the_fixture_covers_every_case_and_they_differ():
    assert sorted(RECORDED) == sorted(c[0] for c in CASES)
    assert len({v["poses_sha256"] for v in RECORDED.values()}) == len(CASES)
