"""The axes of a sweep (swarm/runner/sweep/axes.py, grid.py): a flag's values read,
Python's checked, the grid spanned, and every point's config checked before a run."""

from __future__ import annotations

import math

import pytest

from swarm.cli import build_parser
from swarm.config import ConfigError, load_config, parse_assignment
from swarm.runner.sweep.axes import api_axes, cli_axes, parse_set, split_values
from swarm.runner.sweep.execute import up_flags
from swarm.runner.sweep.grid import (
    PYTHON_LABELS,
    Point,
    checked_configs,
    grid,
    point_config,
    run_columns,
    run_name,
    toml_value,
)
from tests.conftest import CONFIGS

EXP1 = load_config(CONFIGS / "exp1.toml")


@pytest.mark.parametrize(("text", "pieces"), [
    ("0.3,0.5, 0.9", ["0.3", "0.5", "0.9"]),
    ("[0,0,12,12],[0,0,20,20]", ["[0,0,12,12]", "[0,0,20,20]"]),
    ('"a,b",c', ['"a,b"', "c"]),
    ("{k = 1, p = 2},{k = 3}", ["{k = 1, p = 2}", "{k = 3}"]),
    ("[[1,2],[3,4]],[]", ["[[1,2],[3,4]]", "[]"]),
    ("lphi", ["lphi"]),
])
def test_values_split_on_the_commas_outside_brackets_and_quotes(text, pieces):
    assert split_values(text) == pieces


def test_a_set_axis_reads_each_value_as_set_does():
    assert parse_set("apf.k_att=0.3,0.5,0.9") == ("apf.k_att", [0.3, 0.5, 0.9])
    assert parse_set("world.bounds=[0,0,12,12],[0,0,20,20]") == \
        ("world.bounds", [[0, 0, 12, 12], [0, 0, 20, 20]])
    assert parse_set("laws.default=lphi, apf") == ("laws.default", ["lphi", "apf"])
    assert parse_set('description="a, b",c') == ("description", ["a, b", "c"])


@pytest.mark.parametrize(("text", "said"), [
    ("apf.k_att", "--set: expected KEY=V1,V2,..., e.g. apf.k_att=0.3,0.5 (got 'apf.k_att')"),
    ("=0.3", "--set: expected KEY=V1,V2,..., e.g. apf.k_att=0.3,0.5 (got '=0.3')"),
    ("apf.k_att=0.3,,0.5", "--set: apf.k_att: an empty value in '0.3,,0.5'"),
    ("apf.k_att=", "--set: apf.k_att: an empty value in ''"),
])
def test_a_bad_set_axis_is_one_line(text, said):
    with pytest.raises(ConfigError) as exc:
        parse_set(text)
    assert str(exc.value) == said


def test_the_flags_give_the_axes_in_their_order_and_none_gives_the_network_grid():
    args = build_parser().parse_args(
        ["sweep", "c.toml", "--set", "apf.k_att=0.3,0.9", "--law", "apf,lphi",
         "--latency", "0,0.1", "--set", "followers.0.d=2,3", "--latency", "0.2"])
    axes = cli_axes(args.axes)
    assert [(a.names, a.values) for a in axes] == [
        (("apf.k_att",), ((0.3,), (0.9,))), (("law",), (("apf",), ("lphi",))),
        (("followers.0.d",), ((2,), (3,))), (("latency",), ((0.2,),))]
    assert [a.label for a in axes] == ["--set apf.k_att", "--law", "--set followers.0.d",
                                       "--latency"]
    default = cli_axes(build_parser().parse_args(["sweep", "c.toml"]).axes)
    assert [(a.names, len(a.values)) for a in default] == [(("latency",), 5),
                                                           (("dropout",), 3)]


@pytest.mark.parametrize(("given", "said"), [
    ([("set", "apf.k_att=1"), ("set", "apf.k_att=2")], "--set apf.k_att: apf.k_att is an "
                                                       "axis twice"),
    ([("preset", "swarm,papr")], "--preset: 'papr' is not one of swarm, paper"),
    ([("law", "apf,,lphi")], "--law: expected comma-separated names (got 'apf,,lphi')"),
    ([("dropout", "0,1.5")], "--dropout: every value must be in [0.0, 1.0] (got '0,1.5')"),
    ([("jitter", "x")], "--jitter: expected comma-separated numbers (got 'x')"),
])
def test_a_bad_flag_is_one_line(given, said):
    with pytest.raises(ConfigError) as exc:
        cli_axes(given)
    assert str(exc.value) == said


def test_python_axes_are_checked_as_the_flags_are():
    axes = api_axes({"law": ["apf", "lphi"], ("latency", "jitter"): [(0, 0), (0.1, 0.02)],
                     "apf.k_att": (0.5,)})
    assert [(a.names, a.values) for a in axes] == [
        (("law",), (("apf",), ("lphi",))),
        (("latency", "jitter"), ((0.0, 0.0), (0.1, 0.02))),
        (("apf.k_att",), ((0.5,),))]
    assert isinstance(axes[1].values[0][0], float)


@pytest.mark.parametrize(("axes", "said"), [
    ({"law": "apf,lphi"}, "axes['law']: needs a list of values, at least one (got 'apf,lphi')"),
    ({"latency": []}, "axes['latency']: needs a list of values, at least one (got [])"),
    ({"latency": [0, -0.1]}, "axes['latency']: every value must be a number in [0.0, inf] "
                             "(got -0.1)"),
    ({"dropout": [True]}, "axes['dropout']: every value must be a number in [0.0, 1.0] "
                          "(got True)"),
    ({"pose_noise": [math.nan]}, "axes['pose_noise']: every value must be a number in "
                                 "[0.0, inf] (got nan)"),
    ({"law": [3]}, "axes['law']: every value must be a name (got 3)"),
    ({"preset": ["papr"]}, "axes['preset']: 'papr' is not one of swarm, paper"),
    ({("latency", "jitter"): [(0.1,)]}, "axes[('latency', 'jitter')]: every value must be "
                                        "a tuple of 2 (got (0.1,))"),
    ({3: [1]}, "axes: a key must be an axis name or a tuple of them (got 3)"),
    ({"latency": [0], ("dropout", "latency"): [(0, 0)]},
     "axes[('dropout', 'latency')]: latency is an axis twice"),
])
def test_a_bad_python_axis_is_one_line(axes, said):
    with pytest.raises(ConfigError) as exc:
        api_axes(axes)
    assert str(exc.value) == said


def test_the_grid_is_every_combination_the_first_axis_outermost_tuples_side_by_side():
    axes = api_axes({"law": ["apf", "lphi"], ("latency", "jitter"): [(0, 0), (0.1, 0.02)]})
    points = grid(axes)
    assert [p.values for p in points] == [
        {"law": "apf", "latency": 0.0, "jitter": 0.0},
        {"law": "apf", "latency": 0.1, "jitter": 0.02},
        {"law": "lphi", "latency": 0.0, "jitter": 0.0},
        {"law": "lphi", "latency": 0.1, "jitter": 0.02}]
    assert [p.index for p in points] == [0, 1, 2, 3]
    assert grid([]) == [Point(0, ())]


def test_a_point_config_is_what_swarm_up_makes_of_its_flags():
    values = {"law": "lphi", "latency": 0.1, "jitter": 0.02, "pose_noise": 0.01,
              "preset": "paper", "apf.k_att": 0.9, "sim.max_time_s": 20.0}
    cfg = point_config(EXP1, values, seed=3)
    assert (cfg.laws.default, cfg.faults.latency_s, cfg.faults.jitter_s,
            cfg.noise.pose_sigma_m, cfg.preset, cfg.apf.k_att, cfg.sim.max_time_s,
            cfg.sim.seed) == ("lphi", 0.1, 0.02, 0.01, "paper", 0.9, 20.0, 3)
    point = grid(api_axes({k: [v] for k, v in values.items()}))[0]
    assert run_columns(cfg, point) == {
        "latency_s": 0.1, "jitter_s": 0.02, "dropout": 0.0, "pose_noise_m": 0.01,
        "law": "lphi", "preset": "paper", "apf.k_att": 0.9, "sim.max_time_s": 20.0}
    # the distributed run is swarm up with these flags: its parser takes every one
    flags = up_flags(point, 3)
    args = build_parser().parse_args(["up", "c.toml", *flags])
    assert (args.law, args.latency, args.jitter, args.pose_noise, args.preset, args.seed) \
        == ("lphi", 0.1, 0.02, 0.01, "paper", 3)
    assert dict(parse_assignment(a) for a in args.assign) == \
        {"apf.k_att": 0.9, "sim.max_time_s": 20.0}


@pytest.mark.parametrize("value", [0.3, 2, True, "lphi", 'a "quoted", one', [0, 0, 12, 12],
                                   {"k": 1.5, "mode": "x"}, [[1, 2], []], [True, "x"],
                                   math.inf, 1e-7])
def test_a_value_goes_to_the_command_line_and_back_unchanged(value):
    assert parse_assignment(f"key={toml_value(value)}")[1] == value


def test_every_point_is_checked_and_the_first_refused_names_itself():
    good = api_axes({"law": ["apf", "lphi"], "apf.k_att": [0.3, 0.9]})
    assert [c.apf.k_att for c in checked_configs(EXP1, grid(good))] == [0.3, 0.9, 0.3, 0.9]
    cases = [
        ({"law": ["apf"], "apf.k_att": [0.3, -1]},
         "axes: apf.k_att: Input should be greater than 0 (at the grid point law=apf, "
         "apf.k_att=-1)"),
        ({"law": ["apf", "nope"]},
         "axes['law']: unknown law 'nope': not a built-in"),
        ({"latancy": [0.1]},
         "axes: latancy: unknown key (at the grid point latancy=0.1)"),
        ({"followers.3.d": [2.0]},
         "axes: followers.3.d: followers has 1 entries, indexed 0..0 (got '3') (at the grid "
         "point followers.3.d=2.0)"),
    ]
    for axes, said in cases:
        with pytest.raises(ConfigError) as exc:
            checked_configs(EXP1, grid(api_axes(axes)), PYTHON_LABELS)
        assert str(exc.value).startswith(said), str(exc.value)


def test_a_run_folder_is_named_by_its_point():
    point = grid(api_axes({"latency": [0.1], "dropout": [0], "law": ["lphi"],
                           "world.bounds": [[0, 0, 12, 12]]}))[0]
    assert run_name(point, 2) == "lat0.1-drop0-lphi-world.bounds=_0_0_12_12_-seed2"
    assert run_name(grid(api_axes({"description": ["x" * 200]}))[0], 0) == "p0-seed0"
