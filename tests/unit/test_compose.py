"""docker-compose.yml: valid by the compose specification, and its router speaks the
zenoh minor version that the Python package pins."""

from __future__ import annotations

import importlib.metadata
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
COMPOSE_FILES = sorted(ROOT.glob("docker-compose*.yml"))


@pytest.mark.parametrize("path", COMPOSE_FILES, ids=[p.name for p in COMPOSE_FILES])
def test_compose_file_validates_against_the_compose_spec(path):
    exe = shutil.which("check-jsonschema", path=str(Path(sys.executable).parent))
    assert exe, "check-jsonschema is a test dependency"
    out = subprocess.run([exe, "--builtin-schema", "vendor.compose-spec", str(path)],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_the_validator_refuses_a_broken_compose_file(tmp_path):
    bad = tmp_path / "docker-compose.yml"
    bad.write_text("services:\n  router:\n    image: 3\n    ports: 7447\n")
    exe = shutil.which("check-jsonschema", path=str(Path(sys.executable).parent))
    assert subprocess.run([exe, "--builtin-schema", "vendor.compose-spec", str(bad)],
                          capture_output=True).returncode != 0


def minor(version: str) -> tuple[int, int]:
    major, minor_, *_ = (int(x) for x in re.findall(r"\d+", version))
    return major, minor_


def test_router_image_matches_the_pinned_zenoh_minor():
    pins = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    pin = next(d for d in pins if d.startswith("eclipse-zenoh"))
    low = re.search(r">=([\d.]+)", pin).group(1)
    high = re.search(r"<([\d.]+)", pin).group(1)
    assert minor(high) == (minor(low)[0], minor(low)[1] + 1), pin  # exactly one minor
    for path in COMPOSE_FILES:
        image = yaml.safe_load(path.read_text())["services"]["router"]["image"]
        assert image.startswith("eclipse/zenoh:"), image
        assert minor(image.split(":", 1)[1]) == minor(low), (path.name, image, pin)
    assert minor(importlib.metadata.version("eclipse-zenoh")) == minor(low)


def test_no_compose_router_publishes_an_open_port():
    for path in COMPOSE_FILES:
        router = yaml.safe_load(path.read_text())["services"]["router"]
        if "ports" in router:
            assert "tls/" in " ".join(router["command"]), (path.name, "plain tcp published")
