"""Shared test helpers."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
EXPERIMENTS = [f"exp{i}" for i in range(1, 8)]


@pytest.fixture(scope="session")
def paper_experiments() -> dict:
    with open(ROOT / "docs" / "reference" / "experiments.toml", "rb") as fh:
        return tomllib.load(fh)
