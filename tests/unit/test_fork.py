"""``swarm up --from FILE --at T --in-process``: a fork of a log is its parent from the
snapshot's tick on, byte for byte, with nothing changed; with a change, a new run that
names its parent and the change; bad input is one line, exit 2, nothing written.
(The distributed forks: tests/integration/test_fork_runs.py.)"""

from __future__ import annotations

import json
import shutil

import pytest

from swarm.bus.codec import decode
from swarm.cli import main
from swarm.logs.reader import iter_messages
from swarm.logs.recover import recover
from swarm.logs.verify import verify
from tests.conftest import CONFIGS
from tests.unit.runlogs import LAYOUTS, exp7_doc, write_log

#: exp7 for 12 s with faults and noise, a snapshot every second.
SETS = ["sim.max_time_s=12.0", "log.snapshot_every_s=1.0", "faults.latency_s=0.1",
        "faults.jitter_s=0.02", "faults.dropout=0.2", "noise.pose_sigma_m=0.01",
        "noise.v_sigma_mps=0.01", "sim.seed=3"]


def up(*argv: str) -> int:
    return main(["up", *argv])


@pytest.fixture(scope="module")
def parent(tmp_path_factory):
    out = tmp_path_factory.mktemp("parent") / "run"
    args = [str(CONFIGS / "exp7.toml"), "--in-process", "--out", str(out)]
    assert up(*args, *(a for s in SETS for a in ("--set", s))) in (0, 1)
    return out / "run.mcap"


def bus_from(path, tick):
    """The run's messages from ``tick`` on (and its path and done), key leaf and bytes."""
    out = []
    for m in iter_messages(path):
        if not m.topic.startswith("swarm/"):
            continue
        leaf = m.topic.split("/", 2)[2]
        t = None if leaf.startswith("path/") else decode(m.data).get("tick")
        if leaf.startswith("path/") or leaf == "event/done" or (t is not None and t >= tick):
            out.append((leaf, m.data))
    return sorted(out)


def test_a_fork_with_nothing_changed_is_its_parent_from_the_tick_on(parent, tmp_path, capsys):
    assert up("--from", str(parent), "--at", "6.43", "--in-process", "--out",
              str(tmp_path / "f")) in (0, 1)
    assert "forking" in capsys.readouterr().out
    fork = tmp_path / "f" / "run.mcap"
    assert bus_from(fork, 120) == [m for m in bus_from(parent, 120) if m[0] != "event/start"]
    result = json.loads((tmp_path / "f" / "result.json").read_text())
    assert result["parent"]["tick"] == 120 and result["parent"]["file"] == str(parent)
    assert result["changes"] == []
    assert result["counts"] == json.loads((parent.parent / "result.json").read_text())["counts"]
    assert verify(fork).missing is None and verify(fork).first_tick == 120


def test_a_fork_with_a_change_names_its_parent_and_the_change(parent, tmp_path):
    assert up("--from", str(parent), "--at", "3", "--in-process", "--out", str(tmp_path / "f"),
              "--law", "lphi", "--set", "apf.k_att=0.9") in (0, 1)
    result = json.loads((tmp_path / "f" / "result.json").read_text())
    assert result["changes"] == ["--law lphi", "--set apf.k_att=0.9"]
    assert result["parent"]["tick"] == 60
    fork = tmp_path / "f" / "run.mcap"
    clocks = [(k, d) for k, d in bus_from(fork, 60) if k == "clock"]
    assert clocks[0] in bus_from(parent, 60)  # the same state at the fork's tick
    assert clocks[5] not in bus_from(parent, 60)  # then the other law
    assert verify(fork).missing is None


def no_snapshots(tmp_path):
    d = exp7_doc(2.0)
    d["log"] = {"snapshot_every_s": 0}
    return write_log(tmp_path / "none.mcap", d)


def without(tmp_path, parent, robot):
    """The parent's log without ``robot``'s snapshots (a controller of someone else's)."""
    d = exp7_doc(2.0)
    d["log"] = {"snapshot_every_s": 1.0}
    return write_log(tmp_path / "nof2.mcap", d, drop=lambda k, _t: k == f"state/{robot}")


def joined(tmp_path):
    """A log with a robot ``late`` that joined at 1 s (a scheduled join)."""
    d = exp7_doc(3.0)
    d["log"] = {"snapshot_every_s": 1.0}
    return write_log(tmp_path / "joined.mcap", d)


@pytest.mark.parametrize(("argv", "expected"), [
    (["--from", "{none}", "--at", "1"], "{none}: the log holds no snapshot"),
    (["--from", "{parent}", "--at", "99"], "{parent}: --at 99 s is past the log's end"),
    (["--from", "{parent}", "--at", "-1"], "--at: must be a time >= 0 s"),
    (["--from", "{parent}"], "--from: needs --at T"),
    (["--at", "3"], "--from: needs --at T"),
    (["{config}", "--from", "{parent}", "--at", "3"], "--from: forks the config of its log"),
    (["--from", "{tmp}/nothing.mcap", "--at", "3"], "--from: {tmp}/nothing.mcap: no such file"),
    (["--from", "{tmp}", "--at", "3"], "--from: {tmp}: is a folder"),
    (["--from", "{garbage}", "--at", "3"], "{garbage}: not an MCAP file"),
    (["--from", "{nof2}", "--at", "1"], "{nof2}: the snapshot of tick 20: holds no state of "
                                        "f2, which world drove then"),
    (["--from", "{joined}", "--at", "2", "--set", "events=[]"],
     "{joined}: the snapshot of tick 40: late is no robot of the fork's config"),
    (["--from", "{parent}", "--at", "3", "--set", "sim.dt=0.1"],
     "--set: a fork keeps its parent's sim.dt"),
    (["--from", "{parent}", "--at", "3", "--set", "apf.nothing=1"], "--set: apf.nothing"),
    ([], "up: a CONFIG to run, or --from FILE --at T"),
], ids=["no-snapshots", "past-the-end", "negative", "no-at", "no-from", "both", "no-file",
        "folder", "garbage", "no-state", "not-of-the-config", "dt-changed", "unknown-key",
        "nothing"])
def test_bad_input_is_one_line_and_exit_2(argv, expected, parent, tmp_path, capsys):
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"\x00" * 100)
    names = {"parent": parent, "tmp": tmp_path, "config": CONFIGS / "exp7.toml",
             "none": no_snapshots(tmp_path), "garbage": garbage,
             "nof2": without(tmp_path, parent, "f2"), "joined": joined(tmp_path)}
    out = tmp_path / "out"
    rc = up(*[a.format(**names) for a in argv], "--in-process", "--out", str(out))
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith("swarm: error: " + expected.format(**names)), err
    assert not out.exists()


@pytest.mark.parametrize("fraction", [0.05, 0.3, 0.6, 0.95])
@pytest.mark.parametrize("recovered", [False, True])
def test_a_truncated_log_forks_or_is_one_line(fraction, recovered, parent, tmp_path, capsys):
    """Cut anywhere (and then recovered, or not): a fork from what is left runs, or says
    in one line why it cannot; never a traceback, never a half-written run folder."""
    cut = tmp_path / "cut.mcap"
    data = parent.read_bytes()
    cut.write_bytes(data[: int(len(data) * fraction)])
    source = cut
    if recovered:
        source = recover(cut, tmp_path / "rec.mcap").out
    out = tmp_path / "out"
    rc = up("--from", str(source), "--at", "1", "--in-process", "--out", str(out))
    err = capsys.readouterr().err.strip()
    if rc == 2:
        assert len(err.splitlines()) == 1 and err.startswith("swarm: error: "), err
        assert not out.exists()
    else:
        assert rc in (0, 1) and "Traceback" not in err, err
        assert verify(out / "run.mcap").missing is None
    shutil.rmtree(out, ignore_errors=True)


@pytest.mark.parametrize("layout", LAYOUTS)
def test_a_log_of_any_layout_forks_into_its_run(layout, tmp_path, capsys):
    """A log of today's layout, of layout 2 or of the release before layout 2 (its
    snapshots and clocks as then): the fork, logged in today's, is its parent from the
    snapshot's tick on."""
    from swarm.logs.compare import divergence

    doc = exp7_doc(3.0, latency_s=0.1, dropout=0.2)
    doc["log"] = {"snapshot_every_s": 1.0}
    old = write_log(tmp_path / "old.mcap", doc, layout=layout)  # the config's seed
    assert up("--from", str(old), "--at", "1.5", "--in-process", "--out",
              str(tmp_path / "f")) in (0, 1)
    assert "forking" in capsys.readouterr().out
    fork = tmp_path / "f" / "run.mcap"
    assert verify(old).missing is None
    assert verify(fork).missing is None and verify(fork).first_tick == 20
    assert divergence(old, fork, from_tick=20) is None


def test_a_fork_at_tick_0_verifies_against_its_first_snapshot(parent, tmp_path):
    """A fork at tick 0 has no ``event/start`` either (its parent put it): verify takes
    what world had put before from the fork's first snapshot at tick 0 too (it took
    none there, and found ``event/start`` missing)."""
    assert up("--from", str(parent), "--at", "0", "--in-process", "--out",
              str(tmp_path / "f")) in (0, 1)
    fork = tmp_path / "f" / "run.mcap"
    assert bus_from(fork, 0) == [m for m in bus_from(parent, 0) if m[0] != "event/start"]
    found = verify(fork)
    assert found.missing is None and found.first_tick == 0
