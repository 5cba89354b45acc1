"""A compose file of the repository brought up under podman-compose, its nodes awaited,
and everything torn down: containers, pods and networks, on failure too.

The compose file is copied byte for byte into a folder of the test's own (its relative
``./runs`` and ``./secrets`` land there). A second compose file changes only the
router service's ``image:`` and ``command:``: ``swarm router`` in the project's image in
place of zenohd's image, which no registry here serves. Every other service runs as the
file says, ``image: swarm:latest`` being the image built from the Dockerfile.
"""

from __future__ import annotations

import contextlib
import json
import shlex
import shutil
import subprocess
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from tests.containers.podman import PROJECT_LABEL, Podman

#: zenohd's options that ``swarm router`` takes as they are (it has scouting off always).
_SAME_OPTIONS = {"-l", "--listen", "-e", "--connect", "-c", "--config"}


def swarm_router_command(zenohd: Sequence[str]) -> list[str]:
    """``swarm router`` with what zenohd's ``command`` asks for: its endpoints or its
    config file. A plain endpoint other hosts could reach needs ``--insecure`` with
    swarm router: the compose network is the containers' own (no port is published,
    tests/unit/test_compose.py)."""
    args = list(zenohd)
    out = ["router"]
    for i, arg in enumerate(args):
        if arg in _SAME_OPTIONS:
            out += [arg, args[i + 1]]
        elif arg != "--no-multicast-scouting" and args[i - 1] not in _SAME_OPTIONS:
            raise ValueError(f"zenohd option {arg!r} has no swarm router equivalent here")
    if any(out[i] in ("-l", "--listen") and out[i + 1].startswith("tcp/")
           for i in range(len(out) - 1)):
        out.append("--insecure")
    return out


#: How long the test's router waits in its container before it listens (s): the
#: nodes then start before it for sure, as they may in any compose run (``depends_on``
#: orders starts, not readiness), and must wait for it (``swarm node --router-wait``).
ROUTER_DELAY_S = 3


def router_override(compose_file: Path, image: str, subnet: int,
                    delay_s: int = ROUTER_DELAY_S) -> str:
    """The second compose file: the router service as ``swarm router`` in ``image``,
    started ``delay_s`` after its container, at a fixed address of the project's
    network ``10.213.<subnet>.0/24`` that every node has in its ``/etc/hosts`` as
    ``router``.

    The fixed address is podman's, not the project's, need: aardvark-dns (podman's
    name server for compose networks) starts again as each container starts, and a
    lookup of ``router`` made meanwhile took 25 s and then failed ("Name or service
    not known"; Debian's podman 4.3), where Docker's embedded DNS does not restart.
    The compose files themselves keep the service name (``tcp/router:7447``)."""
    services = yaml.safe_load(compose_file.read_text())["services"]
    router = services["router"]
    command = " ".join(shlex.quote(a) for a in swarm_router_command(router["command"]))
    address = f"10.213.{subnet}.250"
    nodes = {name: {"extra_hosts": [f"router:{address}"]} for name in services
             if name != "router"}
    return yaml.safe_dump({
        "networks": {"default": {"ipam": {"config": [{"subnet": f"10.213.{subnet}.0/24"}]}}},
        "services": {**nodes, "router": {
            "image": image, "entrypoint": ["sh", "-c", f"sleep {delay_s}; exec swarm {command}"],
            "command": [], "networks": {"default": {"ipv4_address": address}}}}})


@dataclass
class ComposeProject:
    """One compose project under podman-compose, in ``workdir``."""

    podman: Podman
    workdir: Path
    files: list[str]
    name: str

    def compose(self, *args: str, timeout_s: float = 300, check: bool = True):
        return self.podman.compose(self.name, self.files, *args, cwd=self.workdir,
                                   timeout_s=timeout_s, check=check)

    def containers(self) -> dict[str, str]:
        """The project's containers, service name -> container name."""
        out = self.podman.run("ps", "--all", "--filter", f"label={PROJECT_LABEL}={self.name}",
                              "--format", "json").stdout
        return {c["Labels"]["com.docker.compose.service"]: c["Names"][0]
                for c in json.loads(out or "[]")}

    def wait(self, services: Sequence[str], timeout_s: float) -> dict[str, int]:
        """Each service's exit code, once its container has stopped."""
        names = self.containers()
        missing = sorted(set(services) - set(names))
        assert not missing, f"no container for {missing}: {names}"
        try:
            codes = self.podman.run("wait", *(names[s] for s in services),
                                    timeout_s=timeout_s).stdout.split()
        except subprocess.TimeoutExpired:  # which node is stuck, and what it said
            running = self.podman.run("ps", "--filter", f"label={PROJECT_LABEL}={self.name}",
                                      "--format", "{{.Names}}", check=False).stdout.split()
            raise AssertionError(f"not all of {list(services)} ended within {timeout_s:.0f} s; "
                                 f"still running: {running}\n{self.logs(40)}") from None
        return dict(zip(services, (int(c) for c in codes), strict=True))

    def logs(self, lines: int = 15) -> str:
        out = []
        for service, name in sorted(self.containers().items()):
            done = self.podman.run("logs", "--tail", str(lines), name, check=False)
            out.append(f"--- {service}\n{done.stdout}{done.stderr}")
        return "\n".join(out)

    def leftovers(self) -> list[str]:
        """What of the project podman still has: containers, pods, networks."""
        label = f"label={PROJECT_LABEL}={self.name}"
        found = [f"container {c}" for c in self.containers().values()]
        pods = self.podman.run("pod", "ps", "--filter", f"name=^pod_{self.name}$",
                               "--format", "{{.Name}}").stdout.split()
        networks = self.podman.run("network", "ls", "--filter", label,
                                   "--format", "{{.Name}}").stdout.split()
        return found + [f"pod {p}" for p in pods] + [f"network {n}" for n in networks]

    def remove_by_force(self) -> None:
        for name in self.containers().values():
            self.podman.run("rm", "--force", "--time", "0", name, check=False)
        self.podman.run("pod", "rm", "--force", f"pod_{self.name}", check=False)
        for item in self.leftovers():
            kind, name = item.split(" ", 1)
            if kind == "network":
                self.podman.run("network", "rm", "--force", name, check=False)


@contextlib.contextmanager
def compose_up(podman: Podman, compose_file: Path, override: str, workdir: Path,
               name: str) -> Iterator[ComposeProject]:
    """``compose_file`` (copied into ``workdir``) and ``override`` brought up detached,
    nothing pulled or built; on the way out ``down``, then whatever is left removed by
    force. Something left after a ``down`` that raised nothing fails the test."""
    shutil.copyfile(compose_file, workdir / compose_file.name)
    (workdir / "override.yml").write_text(override)
    project = ComposeProject(podman, workdir, [compose_file.name, "override.yml"], name)
    failed = True
    try:
        project.compose("up", "--detach", "--no-build", "--pull", "never")
        yield project
        failed = False
    finally:
        # every node has ended by now (or the test failed): only the router is left, and
        # the secure one took the whole 10 s grace of before to stop under podman (then
        # SIGKILL); the log it relayed is complete, so 3 s is grace enough
        down = project.compose("down", "--timeout", "3", check=False)
        left = project.leftovers()
        if left:
            project.remove_by_force()
        if not failed:
            assert down.returncode == 0, down.stdout + down.stderr
            assert not left, f"podman-compose down left {left}"
        assert not project.leftovers(), f"could not remove {project.leftovers()}"
