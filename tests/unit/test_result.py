"""``result.json``: one definition (``swarm/runner/result.py``) for the typed value, the
file and ``docs/result.schema.json``; every kind of run's file passes the schema and
reads back unchanged; the sweep reads an error of 0.0 as 0.0.

The kinds a real distributed run makes (joins, kills, the recorder dying, rejected
payloads, secure runs) are checked where the integration tests make them: their
``load_result`` checks every file it reads (``tests/results.py``). Here: in-process
runs of the command line, and a distributed run's result built from real parts.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
import tomli_w
from jsonschema import ValidationError as SchemaError
from pydantic import ValidationError

from swarm.bus.codec import event_msg
from swarm.cli import main
from swarm.config import load_config, to_scenario
from swarm.runner.distributed import Launcher
from swarm.runner.inprocess import run_in_process
from swarm.runner.liveview import LiveView
from swarm.runner.outputs import RunContext, build_result
from swarm.runner.result import (
    RESULT_VERSION,
    parse_result,
    read_result,
    result_schema,
    result_schema_text,
    write_result,
)
from swarm.runner.sweep.execute import read_measures
from tests.conftest import CONFIGS, ROOT
from tests.results import SCHEMA_PATH, VALIDATOR, checked_result, load_result


def test_the_committed_schema_is_the_models_schema():
    assert SCHEMA_PATH.read_text(encoding="utf-8") == result_schema_text(), \
        "docs/result.schema.json is stale: python tools/result_schema.py"
    VALIDATOR.check_schema(result_schema())  # a valid draft 2020-12 schema
    assert result_schema()["$schema"] == "https://json-schema.org/draft/2020-12/schema"


def config_file(tmp_path: Path, name: str, base: str = "exp1", **changes: Any) -> Path:
    """``configs/<base>.toml`` as ``name`` with top-level tables replaced or (None)
    dropped."""
    doc = tomllib.loads((CONFIGS / f"{base}.toml").read_text(encoding="utf-8"))
    doc["name"] = name
    for table, value in changes.items():
        if value is None:
            doc.pop(table, None)
        else:
            doc[table] = value
    path = tmp_path / f"{name}.toml"
    path.write_text(tomli_w.dumps(doc), encoding="utf-8")
    return path


#: printed followers with swirl on exp2: f1 meets the obstacle at 21.2 s
#: (docs/results.md); the run ends unconverged at 25 s
SWIRL = {"guidance": "none", "swirl": 1.0, "speed_alignment": "none",
         "heading_gain": 1.0, "align_heading": False}
JOIN = [{"at": 6.0, "join": {"id": "late", "start": [2.0, 4.5, 0.0], "d": 1.0,
                             "phi": 1.0}}]


@pytest.fixture(scope="module")
def in_process_runs(tmp_path_factory) -> dict[str, tuple[int, Path]]:
    """Exit code and folder of in-process runs of several kinds: converged and
    recorded; unrecorded, no [paper], a scheduled join; a collision, not converged;
    followers in a chain."""
    tmp = tmp_path_factory.mktemp("runs")
    runs = {"converged": (CONFIGS / "exp1.toml", []),
            "joined": (config_file(tmp, "joined", paper=None, events=JOIN), ["--no-record"]),
            "collided": (config_file(tmp, "collided", "exp2", apf=SWIRL,
                                     sim={"max_time_s": 25.0}), ["--no-record"]),
            "chained": (CONFIGS / "chain.toml", ["--no-record"])}
    out = {}
    for kind, (config, flags) in runs.items():
        folder = tmp / kind
        out[kind] = (main(["up", str(config), "--in-process", "--out", str(folder),
                           *flags]), folder)
    return out


def test_every_in_process_kind_of_run_passes_the_schema_and_reads_back(in_process_runs):
    for kind, (code, folder) in in_process_runs.items():
        text = (folder / "result.json").read_text(encoding="utf-8")
        data = load_result(folder)  # the schema, and parse -> dump gives it back
        assert data["result_version"] == RESULT_VERSION and data["mode"] == "in-process"
        assert code == (1 if kind == "collided" else 0), kind
        write_result(folder / "again.json", read_result(folder / "result.json"))
        assert (folder / "again.json").read_text(encoding="utf-8") == text, kind


def test_the_kinds_differ_where_the_schema_says_they_may(in_process_runs):
    converged = load_result(in_process_runs["converged"][1])
    joined = load_result(in_process_runs["joined"][1])
    collided = load_result(in_process_runs["collided"][1])
    chained = load_result(in_process_runs["chained"][1])
    assert converged["mcap"] == "run.mcap" and "paper" in converged
    assert joined["mcap"] is None and "paper" not in joined
    assert [e["kind"] for e in joined["events"]] == ["start", "join"]
    assert [r["id"] for r in joined["robots"]] == ["leader", "f1", "late"]
    assert not collided["completed"] and collided["reason"] == "not converged after 25 s"
    assert collided["collisions"][0]["b"] == "obstacle"
    assert "collision" in [e["kind"] for e in collided["events"]]
    assert [r.get("reference") for r in chained["robots"]] == [None, "leader", "f1", "f2",
                                                               "f3"]
    for data in (converged, joined, collided, chained):  # what only a distributed run has
        assert not {"endpoint", "rejected", "mcap_complete", "startup_s"} & set(data)
        assert data["path"]  # and what only an in-process one has


def distributed_result(tmp_path: Path) -> dict[str, Any]:
    """A distributed run's result as its launcher builds it, from a real run's
    outcome: the recorder died (``mcap_complete`` false), a follower's process exited
    and was restarted, payloads were refused, and a peer put an event whose body says
    it is of another kind."""
    cfg = load_config(CONFIGS / "exp1.toml")
    sc = to_scenario(cfg)
    outcome = run_in_process(sc, 0, keep_trajectory=False)
    ctx = RunContext(cfg, sc, "configs/exp1.toml", tmp_path, 0, "exp1-1-abcdef",
                     "distributed")
    launcher = Launcher(SimpleNamespace(run_id="exp1-1-abcdef"), None, None,  # type: ignore[arg-type]
                        LiveView("exp1", sc, "exp1-1-abcdef"))
    for kind, body in (("start", {"robots": ["leader", "f1"]}),
                       ("leave", {"robot": "f1", "wall": 1.7e9, "kind": 5}),
                       ("stalled", {"robot": "f1", "waited_s": 5.0})):
        launcher.handle(f"swarm/exp1-1-abcdef/event/{kind}", event_msg(2.0, 40, body))
    events = [*launcher.events,
              {"kind": "process_exit", "process": "recorder", "exit_code": -9, "t": 3.5,
               "wall": 1.7e9, "log": "logs/recorder.log"},
              {"kind": "restart", "process": "f1", "pid": 4242, "t": 3.6, "wall": 1.7e9}]
    extra = {"endpoint": "tcp/127.0.0.1:7447", "rate": "max",
             "rejected": {"world": {"cmd/f1": 3}, "launcher": {"event/join": 1}},
             "rejected_total": 4, "mcap": "run.mcap", "mcap_complete": False,
             "real_time_factor": 20.5, "startup_s": 0.4, "lockstep_ticks_per_s": 400.0}
    return build_result(ctx, outcome.done, 1.5, events, extra).to_json_dict()


def test_a_distributed_run_s_result_passes_the_schema(tmp_path):
    data = checked_result(distributed_result(tmp_path))
    assert data["mcap_complete"] is False and data["rejected_total"] == 4
    assert "path" not in data
    kinds = [e["kind"] for e in data["events"]]
    assert kinds == ["start", "leave", "stalled", "process_exit", "restart"]
    assert "tick" not in data["events"][3]  # the launcher's own events have none
    assert data["events"][1] == {"kind": "leave", "t": 2.0, "tick": 40, "robot": "f1",
                                 "wall": 1.7e9}  # the key says the kind, not the body


#: One defect each, which the schema and the typed reader both refuse.
DEFECTS = {
    "an unknown field": lambda r: r.update(colour="red"),
    "a missing field": lambda r: r.pop("ticks"),
    "another version": lambda r: r.update(result_version=2),
    "no version": lambda r: r.pop("result_version"),
    "a wrong type": lambda r: r.update(sim_time_s="long"),
    "a pose of two numbers": lambda r: r["robots"][0].update(final_pose=[1.0, 2.0]),
    "an unknown robot field": lambda r: r["robots"][0].update(speed=1.0),
    "an event without a kind": lambda r: r["events"][0].pop("kind"),
    "null where a field may only be absent": lambda r: r.update(endpoint=None),
    "a robot of another role": lambda r: r["robots"][0].update(role="drone"),
}


@pytest.mark.parametrize("defect", sorted(DEFECTS))
def test_a_defect_is_refused_by_the_schema_and_the_reader(tmp_path, defect):
    data = copy.deepcopy(distributed_result(tmp_path))
    DEFECTS[defect](data)
    with pytest.raises(SchemaError):
        VALIDATOR.validate(data)
    with pytest.raises(ValidationError):
        parse_result(data)


def test_every_field_is_in_docs_result_md():
    doc = (ROOT / "docs" / "result.md").read_text(encoding="utf-8")
    schema = result_schema()
    rows = set(schema["properties"]).union(  # a row of a table each
        *(schema["$defs"][part]["properties"] for part in ("Robot", "Collision", "Event")))
    named = set().union(*(schema["$defs"][part]["properties"]  # named in their row
                          for part in ("SettlingBand", "Paper")))
    missing = sorted({f for f in rows if f"\n| `{f}` |" not in doc}
                     | {f for f in named if f"`{f}`" not in doc})
    assert not missing, f"docs/result.md does not describe {missing}"


def result_with(tmp_path: Path, *, follower: dict[str, Any], **top: Any) -> Path:
    """A run folder whose ``result.json`` is a real one with ``f1``'s and the run's
    fields changed."""
    data = distributed_result(tmp_path)
    next(r for r in data["robots"] if r["id"] == "f1").update(follower)
    data.update(top)
    write_result(tmp_path / "result.json", parse_result(data))
    return tmp_path


def test_the_sweep_reads_an_error_of_zero_as_zero(tmp_path):
    out = result_with(tmp_path, follower={"distance_error_m": 0.0, "angle_error_rad": 0.0},
                      min_separation_m=0.0, time_to_formation_s=0.0)
    row = read_measures(out)
    assert (row.max_distance_error_m, row.max_angle_error_rad) == (0.0, 0.0)
    assert (row.min_separation_m, row.time_to_formation_s) == (0.0, 0.0)


def test_the_sweep_reads_null_as_not_finite(tmp_path):
    out = result_with(tmp_path, follower={"distance_error_m": None, "angle_error_rad": None},
                      min_separation_m=None, time_to_formation_s=None)
    row = read_measures(out)
    assert row.max_distance_error_m == row.max_angle_error_rad == math.inf
    assert row.min_separation_m == math.inf  # never two robots
    assert math.isnan(row.time_to_formation_s)  # never formed


def test_the_sweep_reads_a_missing_result_as_unknown(tmp_path):
    row = read_measures(tmp_path)
    assert not row.completed and math.isnan(row.max_distance_error_m)
    (tmp_path / "result.json").write_text(json.dumps({"ticks": 3}))
    assert math.isnan(read_measures(tmp_path).sim_time_s)
