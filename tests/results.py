"""A run's ``result.json`` as the tests read it: held to ``docs/result.schema.json``
(with ``jsonschema``, as any consumer of the file would) and to the typed reader
(which must give back exactly what it read), then handed over as plain JSON."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from jsonschema import Draft202012Validator

from swarm.runner.result import parse_result
from tests.conftest import ROOT

SCHEMA_PATH = ROOT / "docs" / "result.schema.json"
VALIDATOR = Draft202012Validator(json.loads(SCHEMA_PATH.read_text(encoding="utf-8")))


def checked_result(data: Any) -> dict[str, Any]:
    """``data`` (a decoded ``result.json``), after it passed the schema and read back
    through :func:`swarm.runner.result.parse_result` unchanged."""
    VALIDATOR.validate(data)
    assert parse_result(data).to_json_dict() == data
    return data


def load_result(out: Path) -> dict[str, Any]:
    """The checked ``result.json`` of the run folder ``out``."""
    return checked_result(json.loads((out / "result.json").read_text(encoding="utf-8")))
