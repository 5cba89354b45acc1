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


@pytest.mark.integration
@pytest.mark.parametrize("path", COMPOSE_FILES, ids=[p.name for p in COMPOSE_FILES])
def test_compose_file_validates_against_the_compose_spec(path):
    exe = shutil.which("check-jsonschema", path=str(Path(sys.executable).parent))
    assert exe, "check-jsonschema is a test dependency"
    out = subprocess.run([exe, "--builtin-schema", "vendor.compose-spec", str(path)],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


@pytest.mark.integration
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


def test_swarm_secrets_makes_what_the_secure_compose_file_mounts(tmp_path):
    import json

    from swarm.cli import main

    out = tmp_path / "secrets"
    assert main(["secrets", str(out), str(ROOT / "configs" / "exp7.toml"), "--run", "exp7",
                 "--host", "router", "--mount", "/run/secrets"]) == 0
    compose = yaml.safe_load((ROOT / "docker-compose.secure.yml").read_text())
    declared = {name: spec["file"] for name, spec in compose["secrets"].items()}
    for name, path in declared.items():
        assert (out / Path(path).name).exists(), (name, path)  # ./secrets/<file>
    for service, spec in compose["services"].items():
        mine = set(spec["secrets"])
        name = "router" if service == "router" else service
        assert mine == {"ca.pem", f"{name}.key", f"{name}.pem", f"{name}.json5"}, service
        conf = json.loads((out / f"{name}.json5").read_text())
        assert (out / f"{name}.json5").stat().st_mode & 0o777 == 0o600  # private as made
        tls = conf["transport"]["link"]["tls"]
        assert all(v.startswith("/run/secrets/") for k, v in tls.items()
                   if isinstance(v, str) and k.endswith(("certificate", "private_key"))), tls
        if service != "router":
            assert f"/run/secrets/{name}.json5" in spec["command"]
            assert conf["connect"]["endpoints"] == ["tls/router:7447"]
    assert main(["secrets", str(out), str(ROOT / "configs" / "exp7.toml"),
                 "--run", "exp7"]) == 2  # made once


def test_swarm_router_takes_what_each_compose_router_asks_zenohd_for():
    """The containers tier runs the router service as ``swarm router`` with the same
    endpoints or config (tests/containers/compose.py); an option it cannot map fails."""
    from tests.containers.compose import swarm_router_command

    commands = {p.name: yaml.safe_load(p.read_text())["services"]["router"]["command"]
                for p in COMPOSE_FILES}
    assert swarm_router_command(commands["docker-compose.yml"]) == [
        "router", "-l", "tcp/0.0.0.0:7447", "--insecure"]
    assert swarm_router_command(commands["docker-compose.secure.yml"]) == [
        "router", "-c", "/run/secrets/router.json5"]
    assert swarm_router_command(["-l", "tls/0.0.0.0:7447"]) == ["router", "-l",
                                                                "tls/0.0.0.0:7447"]
    with pytest.raises(ValueError, match="--rest-http-port"):
        swarm_router_command(["-l", "tcp/0.0.0.0:7447", "--rest-http-port", "8000"])
