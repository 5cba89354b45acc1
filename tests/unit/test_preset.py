"""``preset = "paper"``: every refinement of ours really off, and the run says so."""

from __future__ import annotations

from swarm.cli import main
from swarm.config import PAPER_APF, load_config, to_scenario, with_fault_overrides
from swarm.model.gotopose import LeaderController, go_to_pose
from tests.conftest import CONFIGS
from tests.results import load_result


def test_every_switch_is_off_under_the_paper_preset():
    cfg = with_fault_overrides(load_config(CONFIGS / "exp7.toml"), preset="paper")
    sc = to_scenario(cfg)
    assert cfg.preset == "paper"
    assert sc.apf.guidance == "none" and sc.apf.swirl == 0.0
    assert sc.apf.speed_alignment == "none" and sc.apf.heading_gain == 1.0
    assert sc.apf.align_heading is False
    assert sc.gains.printed is True and sc.gains.allow_reverse is False
    ours = to_scenario(load_config(CONFIGS / "exp7.toml"))
    assert ours.apf.guidance == "line_of_sight" and ours.apf.swirl == 1.0
    assert ours.gains.printed is False
    assert set(PAPER_APF) == {"guidance", "swirl", "speed_alignment", "heading_gain",
                              "align_heading"}


def test_the_printed_leader_applies_eq12_to_every_waypoint():
    sc = to_scenario(with_fault_overrides(load_config(CONFIGS / "exp7.toml"), preset="paper"))
    ctrl = LeaderController([(0.0, 0.0), (3.0, 0.0), (3.0, 3.0)], 0.5, sc.gains)
    for pose in [(0.0, 0.5, 2.0), (1.0, -0.3, -1.0), (0.2, 0.0, 3.0)]:  # one far behind
        assert ctrl.command(pose) == go_to_pose(pose, ctrl.target, sc.gains, reverse=False)
        assert ctrl.index == 0  # still the first waypoint: the β term is on out there


def test_the_paper_preset_runs_and_reports_honestly(tmp_path):
    out = tmp_path / "paper"
    code = main(["up", str(CONFIGS / "exp7.toml"), "--in-process", "--preset", "paper",
                 "--out", str(out)])
    result = load_result(out)
    assert result["preset"] == "paper"
    ok = result["completed"] and not result["collisions"] and not result["parked"]
    assert code == (0 if ok else 1)
    ours = tmp_path / "ours"
    assert main(["up", str(CONFIGS / "exp7.toml"), "--in-process", "--out", str(ours)]) == 0
    assert load_result(ours)["preset"] == "swarm"
