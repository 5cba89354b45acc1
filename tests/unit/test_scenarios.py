"""Generated scale scenarios: valid configs of any size, and the shipped ones are theirs."""

from __future__ import annotations

import dataclasses
import math
import tomllib

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from swarm.cli import main
from swarm.config import ConfigError, parse_config, to_scenario
from swarm.model.controllers import FollowerController
from swarm.runner.scenarios import START_GAP_M, StartCells, grid_scenario, grid_slots
from tests.conftest import CONFIGS


@pytest.mark.parametrize("n", [1, 2, 5, 17, 64, 256])
def test_a_grid_of_any_size_is_a_valid_config(n):
    doc = grid_scenario(n)
    cfg = parse_config(doc, f"grid{n}")
    sc = to_scenario(cfg)
    assert len(sc.followers) == n and cfg.name == f"swarm{n}"
    starts = [f.start[:2] for f in sc.followers] + [sc.leader_start[:2]]
    assert min(math.dist(a, b) for i, a in enumerate(starts) for b in starts[i + 1:]) \
        >= START_GAP_M
    assert sorted((f.slot.d, f.slot.phi) for f in sc.followers) == \
        sorted((round(d, 6), round(p, 6)) for d, p in grid_slots(n))


def test_slots_keep_every_neighbour_outside_the_repulsion():
    pts = [(-d * math.cos(p), d * math.sin(p)) for d, p in grid_slots(40)] + [(0.0, 0.0)]
    assert min(math.dist(a, b) for i, a in enumerate(pts) for b in pts[i + 1:]) >= 1.2 - 1e-9


def test_the_shipped_scale_configs_are_the_generators(tmp_path):
    for n in (32, 128):
        out = tmp_path / f"swarm{n}.toml"
        assert main(["scenario", "grid", "--followers", str(n), "-o", str(out)]) == 0
        shipped = tomllib.loads((CONFIGS / f"swarm{n}.toml").read_text())
        assert tomllib.loads(out.read_text()) == shipped


def test_a_config_there_already_is_replaced_only_with_force(tmp_path, capsys):
    out = tmp_path / "mine.toml"
    out.write_text("# a config of my own\n")
    assert main(["scenario", "grid", "--followers", "4", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"swarm: error: {out}: exists already (--force replaces it)", err
    assert out.read_text() == "# a config of my own\n"
    assert main(["scenario", "grid", "--followers", "4", "-o", str(out), "--force"]) == 0
    assert out.read_text().startswith("# generated: swarm scenario grid --followers 4")


@pytest.mark.parametrize("n", ["0", "-1", "10000"])
def test_a_bad_size_is_a_one_line_error(n, capsys):
    assert main(["scenario", "grid", "--followers", n, "-o", "/nonexistent/x.toml"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("swarm: error: --followers: want 1 to 9,999 (one run may have "
                          "10,000 robots"), err
    assert len(err.splitlines()) == 1


@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), max_size=40),
       st.tuples(st.floats(-5, 5), st.floats(-5, 5)))
@example([(0.0, 0.0)], (START_GAP_M, 0.0))  # exactly the gap away: clear
@example([(0.0, 0.0)], (math.nextafter(START_GAP_M, 0), 0.0))  # just inside: not
@example([(0.79, 0.0)], (0.81, 0.0))  # in the next cell, and too close
def test_the_start_cells_answer_as_every_start_would(placed, p):
    cells = StartCells()
    for q in placed:
        cells.add(q)
    assert cells.clear_of(p) == all(math.dist(p, q) >= START_GAP_M for q in placed)


def test_the_largest_grid_is_a_valid_config_and_one_more_robot_is_refused():
    doc = grid_scenario(9_999)
    assert len(parse_config(doc, "grid9999").followers) == 9_999
    doc["followers"].append({"start": [0.5, 0.5, 0.0], "d": 300.0, "phi": 0.0})
    with pytest.raises(ConfigError, match="followers: 10,000 followers and joins; one run "
                                          "may have 10,000 robots, the leader included"):
        parse_config(doc, "grid10000")


def test_the_followers_of_a_process_share_their_maps_indexes():
    sc = to_scenario(parse_config(grid_scenario(3), "grid3"))
    a, b = (FollowerController.for_robot(sc, f.id) for f in sc.followers[:2])
    assert a.obstacles is b.obstacles and a.guide is not None and b.guide is not None
    assert a.guide.grid is b.guide.grid and a.guide is not b.guide  # a guide keeps its own state
    moved = dataclasses.replace(sc, map=dataclasses.replace(
        sc.map, obstacles=sc.map.obstacles[1:]))
    c = FollowerController.for_robot(moved, sc.followers[0].id)
    assert c.obstacles is not a.obstacles and len(c.obstacles) == len(a.obstacles) - 1
