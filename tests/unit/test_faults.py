import math
import tomllib

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarm.config import ConfigError, fault_plan, parse_config
from swarm.model.faults import Burst, FaultyLink, LinkSpec, NewestValue, uniforms
from swarm.model.runtime import WorldInput
from tests.conftest import CONFIGS


@given(st.integers(0, 2**31), st.text(min_size=1, max_size=20), st.integers(0, 10**9))
def test_draws_are_pure_functions_of_seed_link_seq(seed, link, seq):
    a = uniforms(seed, link, seq)
    assert a == uniforms(seed, link, seq)
    assert all(0.0 <= u < 1.0 for u in a)
    assert a != uniforms(seed + 1, link, seq)


def test_bernoulli_loss_rate():
    link = FaultyLink("x->world", LinkSpec(dropout=0.3), seed=7)
    lost = sum(link.send(k, k * 0.05, k)[0] for k in range(20000))
    assert abs(lost / 20000 - 0.3) < 0.015


def loss_runs(pattern):
    runs, current = [], 0
    for lost in pattern:
        if lost:
            current += 1
        elif current:
            runs.append(current)
            current = 0
    return runs


@pytest.mark.parametrize(("p", "r"), [(0.05, 0.5), (0.02, 0.2), (0.1, 0.8)])
def test_gilbert_elliott_bursts_have_mean_length_one_over_r(p, r):
    link = FaultyLink("world->f1", LinkSpec(burst=Burst(p=p, r=r)), seed=3)
    pattern = [link.send(k, k * 0.05, k)[0] for k in range(200_000)]
    runs = loss_runs(pattern)
    mean = sum(runs) / len(runs)
    # the mean of a geometric(r) variable over n runs has sd sqrt(1 - r) / (r sqrt n)
    tolerance = 4 * math.sqrt(1 - r) / (r * math.sqrt(len(runs)))
    assert abs(mean - 1 / r) < tolerance, (mean, 1 / r, len(runs))
    assert abs(sum(pattern) / len(pattern) - p / (p + r)) < 0.01  # stationary loss rate


def test_latency_delays_delivery_in_sim_time():
    link = FaultyLink("world->f1", LinkSpec(latency_s=0.1), seed=0)
    newest = NewestValue(link)
    for k in range(3):
        link.send(k, k * 0.05, k)
    assert newest.update(0.05) is None
    assert newest.update(0.1).payload == 0
    assert newest.update(0.2).payload == 2


@given(st.integers(0, 1000))
def test_jitter_never_reorders_unless_asked(seed):
    link = FaultyLink("world->f1", LinkSpec(latency_s=0.05, jitter_s=0.2), seed=seed)
    for k in range(50):
        link.send(k, k * 0.05, k)
    order = [d.seq for d in link.arrived(100.0)]
    assert order == sorted(order)


def test_reorder_and_normal_jitter_clip_at_zero():
    link = FaultyLink("world->f1", LinkSpec(jitter_s=0.3, jitter="normal", reorder=True), 1)
    delays = [link.send(k, k * 0.05, k)[1] for k in range(2000)]
    assert min(delays) == 0.0 and max(delays) > 0.3
    order = [d.seq for d in link.arrived(1000.0)]
    assert order != sorted(order)  # with reorder asked for, it happens


def test_fault_window():
    link = FaultyLink("f2->world", LinkSpec(dropout=1.0, after_s=1.0), seed=0)
    lost = [link.send(k, k * 0.5, k)[0] for k in range(5)]
    assert lost == [False, False, True, True, True]


def cfg_with(faults):
    with open(CONFIGS / "exp7.toml", "rb") as fh:
        doc = tomllib.load(fh)
    doc["faults"] = faults
    return parse_config(doc, "test.toml")


SPECS = st.just(LinkSpec()) | st.just(LinkSpec(reorder=True)) | st.builds(
    LinkSpec, latency_s=st.sampled_from([0.0, 0.05, 0.12]),
    jitter_s=st.sampled_from([0.0, 0.03]), dropout=st.sampled_from([0.0, 0.3]),
    reorder=st.booleans(), after_s=st.sampled_from([0.0, 0.4]),
    until_s=st.sampled_from([math.inf, 1.0]))


@given(SPECS, st.integers(0, 100), st.lists(st.tuples(st.booleans(), st.sampled_from(
    [0.0, 0.05, 0.1]), st.sampled_from([0.0, 0.0, 0.02])), max_size=40))
def test_send_and_update_is_send_then_update(spec, seed, steps):
    """The shortcut of a perfect link gives what the queue gives, message for message
    (its time may also stand still, a message skip a tick, or be read before it is sent)."""
    short, full = (NewestValue(FaultyLink("world->f1", spec, seed)) for _ in range(2))
    t = 0.0
    for k, (sends, step, early) in enumerate(steps):
        t += step
        if sends:
            got = short.send_and_update(k, t, k, t - early)
            dropped, delay = full.link.send(k, t, k)
            assert got == (dropped, delay, full.update(t - early))
        else:
            assert short.update(t) == full.update(t)
        assert (short.link.delivered, short.link.dropped, short.link._last_deliver_t) == \
            (full.link.delivered, full.link.dropped, full.link._last_deliver_t)


def test_a_perfect_link_takes_the_shortcut_and_a_faulty_one_does_not():
    perfect = NewestValue(FaultyLink("world->f1", LinkSpec(), 0))
    perfect.send_and_update(0, 0.0, "a", 0.0)
    assert not perfect.link._queue and perfect.latest.payload == "a"
    late = NewestValue(FaultyLink("world->f1", LinkSpec(latency_s=0.1), 0))
    assert late.send_and_update(0, 0.0, "a", 0.0)[2] is None
    assert len(late.link._queue) == 1


def test_command_goes_stale_and_the_robot_stops():
    """World's input over 40 ticks: f1's link drops everything from 1 s (its command
    is held, then stale), f2 is perfect (parked at tick 12), f3 sends once, at tick
    5, over a link of 0.1 s: its command arrives while it is silent."""
    cfg = cfg_with({"staleness_s": 0.5, "links": {
        "f1->world": {"dropout": 1.0, "after_s": 1.0}, "f3->world": {"latency_s": 0.1}}})
    world_input = WorldInput(fault_plan(cfg.faults), ["f1", "f2", "f3"], 0)
    ticks, events = [], []
    for k in range(40):
        received = {"f1": (0.3, 0.1), "f2": (0.2, -0.1)}
        if k == 5:
            received["f3"] = (0.1, 0.0)
        commands, notes, stale = world_input.apply(k, k * 0.05, received,
                                                   frozenset({"f2"}) if k == 12 else frozenset())
        ticks.append((commands, notes))
        events += [(k, e) for e in stale]
    assert ticks[19][0]["f1"] == (0.3, 0.1) and ticks[19][1]["f1"] == {"cmd_tick": 19}
    held_cmds, held_notes = ticks[25]
    assert held_cmds["f1"] == (0.3, 0.1) and held_notes["f1"]["cmd_tick"] == 19  # held
    assert held_notes["f1"]["cmd_rx"]["dropped"] is True and "stale" not in held_notes["f1"]
    assert ticks[29][0]["f1"] == (0.3, 0.1)  # 1.45 − 0.95 is not over 0.5
    assert ticks[30][0]["f1"] == (0.0, 0.0) and ticks[30][1]["f1"]["stale"] is True
    assert events == [(16, {"robot": "f3", "stale": True, "cmd_tick": 5}),  # 0.8 − 0.25
                      (30, {"robot": "f1", "stale": True, "cmd_tick": 19})]
    assert [c["f2"] for c, _ in ticks[11:14]] == [(0.2, -0.1), (0.0, 0.0), (0.2, -0.1)]
    assert ticks[12][1]["f2"] == {"parked": True} and ticks[13][1]["f2"] == {"cmd_tick": 13}
    assert [c["f3"] for c, _ in ticks[4:8]] == [(0.0, 0.0)] * 3 + [(0.1, 0.0)]
    assert ticks[5][1]["f3"] == {"cmd_rx": {"dropped": False, "delay": pytest.approx(0.1)},
                                 "cmd_tick": -1}
    assert ticks[7][1]["f3"] == {"cmd_tick": 5}  # arrived at 0.35 s, while f3 was silent


def test_link_spec_precedence_and_bad_link_names():
    cfg = cfg_with({"latency_s": 0.1, "links": {"world->followers": {"dropout": 0.2},
                                                "world->f3": {"latency_s": 0.3}}})
    plan = fault_plan(cfg.faults)
    assert plan.link("world->leader") == LinkSpec(latency_s=0.1)
    assert plan.link("world->f1") == LinkSpec(latency_s=0.1, dropout=0.2)
    assert plan.link("world->f3") == LinkSpec(latency_s=0.3, dropout=0.2)
    assert plan.link("f3->world") == LinkSpec(latency_s=0.1)
    with pytest.raises(ConfigError, match=r"test.toml: faults.links.world->f9: not a link"):
        cfg_with({"links": {"world->f9": {"dropout": 0.1}}})
    with pytest.raises(ConfigError, match=r"faults.dropout: Input should be less than"):
        cfg_with({"dropout": 1.5})
