"""A clock's PoseTable hands the batch kernels its arrays from its floats in one call:
the same ids and floats, bit for bit, that making them robot by robot gives."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from swarm.model.posetable import PoseTable
from swarm.model.tables import pose_arrays

values = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([0.0, -0.0])


@given(st.dictionaries(st.from_regex(r"[a-z0-9]{1,6}", fullmatch=True),
                       st.tuples(values, values, values), max_size=40))
def test_a_tables_arrays_are_its_poses_as_a_dict_gives_them(poses):
    table = PoseTable.from_bytes(tuple(poses), PoseTable.pack(poses))
    ids, xyt = pose_arrays(table)
    expect_ids, expect = pose_arrays(dict(table))  # robot by robot
    assert ids == expect_ids == list(poses)
    assert xyt.shape == expect.shape == (len(poses), 3)
    assert xyt.tobytes() == expect.tobytes()
    assert not xyt.flags.writeable
    assert pose_arrays(table)[1] is xyt  # made once


def test_the_arrays_follow_the_tables_order_not_sorted_ids():
    table = PoseTable(("b", "a"), (1.0, 2.0, 3.0, 4.0, 5.0, 6.0))
    ids, xyt = pose_arrays(table)
    assert ids == ["b", "a"]
    assert np.array_equal(xyt, [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
