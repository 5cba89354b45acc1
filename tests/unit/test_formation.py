import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarm.model.formation import follower_errors, formation_slot, leader_errors
from tests.conftest import EXPERIMENTS


@given(st.floats(-10, 10), st.floats(-10, 10), st.floats(-math.pi, math.pi),
       st.floats(0.1, 5), st.floats(-3, 3))
def test_a_follower_in_its_slot_has_zero_error(x, y, th, d, phi):
    sx, sy = formation_slot((x, y, th), d, phi)
    de, ae = follower_errors((x, y, th), (sx, sy, 0.0), d, phi)
    assert de < 1e-9 and ae < 1e-9


def test_phi_zero_is_behind_and_positive_phi_is_left_rear():
    assert formation_slot((0, 0, 0), 1.0, 0.0) == pytest.approx((-1.0, 0.0))
    assert formation_slot((0, 0, 0), 1.0, math.pi / 2)[1] == pytest.approx(1.0)


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_slot_convention_reproduces_the_papers_final_poses(name, paper_experiments):
    """The brief's convention: the paper's own final poses are near their slots."""
    e = paper_experiments[name]
    leader = tuple(e["paper_final_leader"])
    for pose, d, phi in zip(e["paper_final_followers"], e["d"], e["phi"], strict=True):
        de, ae = follower_errors(leader, tuple(pose), d, phi)
        limit = 0.31 if (name == "exp6" and d == 2.5) else 0.093
        assert de < 0.093 and ae < limit
    de, ae = leader_errors(leader, tuple(e["goal"]))
    assert 0.08 < de < 0.1  # the paper's leaders stop ≈ 0.092 m short


def test_angle_error_wraps():
    _, ae = follower_errors((0, 0, math.pi - 0.01), (1, 0, 0), 1.0, -0.01)
    assert ae == pytest.approx(0.0, abs=1e-9)
