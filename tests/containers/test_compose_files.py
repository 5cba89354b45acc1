"""docker-compose.yml and docker-compose.secure.yml, run for real under podman-compose:
ten containers on the compose file's bridge network, service names resolved by it, the
router being ``swarm router`` (tests/containers/compose.py), started a few seconds late
so that the nodes must wait for it. exp7 must converge and the
recorder's log hold the in-process run's poses bit for bit.
"""

from __future__ import annotations

import os

import pytest
import yaml

from swarm.cli import main as swarm_main
from tests.containers.compose import compose_up, router_override
from tests.containers.podman import ROOT, Podman
from tests.integration.helpers import assert_poses_equal_in_process


def _option(command: list[str], name: str) -> str:
    return command[command.index(name) + 1]


@pytest.mark.parametrize("compose_name", ["docker-compose.yml", "docker-compose.secure.yml"])
def test_the_compose_file_under_podman_logs_the_in_process_poses(compose_name, podman: Podman,
                                                                   image: str, tmp_path):
    compose_file = ROOT / compose_name
    services = yaml.safe_load(compose_file.read_text())["services"]
    world = services["world"]["command"]
    config, run_id = ROOT / world[2], _option(world, "--run")
    log = _option(services["recorder"]["command"], "--out")  # /runs/..., ./runs mounted
    if "secure" in compose_name:  # its header's first step: the run's certificates
        assert swarm_main(["secrets", str(tmp_path / "secrets"), str(config), "--run", run_id,
                           "--host", "router", "--mount", "/run/secrets"]) == 0
    (tmp_path / "runs").mkdir()
    nodes = [name for name in services if name != "router"]
    project = f"swarmtest{os.getpid()}{'secure' if 'secure' in compose_name else 'plain'}"
    subnet = (os.getpid() * 2 + ("secure" in compose_name)) % 250  # two projects at once
    with compose_up(podman, compose_file, router_override(compose_file, image, subnet),
                    tmp_path, project) as run:
        codes = run.wait(nodes, timeout_s=300)
        logs = run.logs()
        assert codes == dict.fromkeys(nodes, 0), logs
        # the router listened ROUTER_DELAY_S after its container started: nodes waited
        assert "s for a router at" in logs, logs
    assert_poses_equal_in_process(tmp_path / "runs" / os.path.basename(log), config, run_id)
