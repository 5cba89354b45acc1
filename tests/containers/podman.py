"""Podman for the containers tier: the project's image built offline from its Dockerfile,
and compose projects brought up and torn down with nothing left behind.

No image registry is reachable on the machines this project runs on, so nothing is
pulled: the base image is a Debian made with ``debootstrap`` (python3 and python3-venv
added in a chroot) and imported with ``podman import``; the project's dependencies come
from a wheelhouse made by ``pip wheel`` here and mounted into the build
(``PIP_OPTIONS="--no-index --find-links /wheels"``, the Dockerfile's build argument).

Podman gets a store of its own (``CACHE/storage``, through ``CONTAINERS_STORAGE_CONF``)
and a containers.conf of its own (``CONTAINERS_CONF``): the user's images and
containers are not touched, and the image is tagged ``swarm:latest`` there so that the
compose files' services run as written. That containers.conf sets what a machine of
this kind needs: the ``runc`` runtime with the ``cgroupfs`` manager (``crun`` refuses
its hybrid cgroup layout) and default ulimits no higher than this process's own (podman
asks for more than the sandbox lets a container have, and runc fails to start it).
Networks stay in podman's usual place, so that podman sees every bridge when it picks a
free one.

What is expensive is cached under :data:`CACHE` and keyed by what it depends on: the
base image's tarball by suite, architecture and :data:`RECIPE`; the wheelhouse by the
project's dependencies, this Python and this platform. The project itself is built into
the image from source on every run.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tests.tiers import liveness_s

ROOT = Path(__file__).resolve().parents[2]

#: Where the tier keeps what outlives a run: base image tarball, wheelhouse, store.
CACHE = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "swarm-containers"

#: Podman's run-time state: where it does not outlive a reboot, and the same on every
#: run (podman refuses a store whose recorded run-time paths have changed).
_UID = getattr(os, "geteuid", lambda: -1)()  # -1: not a POSIX system (why_not says so)
RUNTIME = (Path("/run/swarm-containers") if _UID == 0
           else Path(os.environ.get("XDG_RUNTIME_DIR") or tempfile.gettempdir())
           / f"swarm-containers-{_UID}")

#: Debian 12: its python3 is 3.11, the Python the wheelhouse is built for.
SUITE = "bookworm"
BASE_PACKAGES = ("python3", "python3-venv")
#: Bump when the base image's recipe changes, so that a cached tarball is made anew.
RECIPE = 1

#: The tag the compose files' services ask for (``image: swarm:latest``).
IMAGE = "localhost/swarm:latest"

#: The label podman-compose puts on what it makes for a project.
PROJECT_LABEL = "io.podman.compose.project"


def _tail(text: str, lines: int = 30) -> str:
    return "\n".join(text.splitlines()[-lines:])


def run_checked(cmd: Sequence[str], timeout_s: float, env: dict[str, str] | None = None,
         cwd: Path | None = None, check: bool = True) -> subprocess.CompletedProcess[str]:
    """``cmd``, its output captured; a failure raises with the command and its last lines."""
    done = subprocess.run(list(cmd), capture_output=True, text=True, errors="replace",
                          timeout=liveness_s(timeout_s), env=env, cwd=cwd)
    if check and done.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} exited {done.returncode}:\n"
                             f"{_tail(done.stdout + done.stderr)}")
    return done


def podman_compose_exe() -> str | None:
    """podman-compose of this virtualenv (the test extra), else of the PATH."""
    return (shutil.which("podman-compose", path=str(Path(sys.executable).parent))
            or shutil.which("podman-compose"))


def _ulimits() -> list[str]:
    """Containers' nofile and nproc: this process's hard limits, nproc also no more than
    the kernel's pid_max (podman lowers its own to that; a container may not exceed it)."""
    def hard(which: int, cap: int) -> int:
        limit = resource.getrlimit(which)[1]
        return cap if limit == resource.RLIM_INFINITY else min(limit, cap)
    pid_max = int(Path("/proc/sys/kernel/pid_max").read_text())
    nofile = hard(resource.RLIMIT_NOFILE, 1 << 20)
    nproc = hard(resource.RLIMIT_NPROC, pid_max)
    return [f"nofile={nofile}:{nofile}", f"nproc={nproc}:{nproc}"]


def podman_env(cache: Path = CACHE, runtime: Path = RUNTIME) -> dict[str, str]:
    """The environment of every podman command of the tier: its own containers.conf and
    storage.conf, written here (cheap: on every call)."""
    cache.mkdir(parents=True, exist_ok=True)
    runtime.mkdir(parents=True, exist_ok=True, mode=0o700)
    containers_conf = cache / "containers.conf"
    containers_conf.write_text(
        "[containers]\n"
        f"default_ulimits = {json.dumps(_ulimits())}\n"
        "[engine]\n"
        'runtime = "runc"\n'
        'cgroup_manager = "cgroupfs"\n'
        'events_logger = "file"\n'
        f"tmp_dir = {json.dumps(str(runtime / 'libpod'))}\n")
    storage_conf = cache / "storage.conf"
    storage_conf.write_text(
        "[storage]\n"
        'driver = "overlay"\n'
        f"graphroot = {json.dumps(str(cache / 'storage'))}\n"
        f"runroot = {json.dumps(str(runtime / 'storage'))}\n")
    return {**os.environ, "CONTAINERS_CONF": str(containers_conf),
            "CONTAINERS_STORAGE_CONF": str(storage_conf)}


def system_exe(name: str) -> str | None:
    """``name`` on the PATH or in the sbin folders (debootstrap and chroot live there,
    and a PATH need not name them)."""
    return shutil.which(name, path=os.pathsep.join(
        [os.environ.get("PATH", ""), "/usr/sbin", "/sbin"]))


def base_tarball(cache: Path = CACHE) -> Path:
    return cache / f"base-debian-{SUITE}-{platform.machine()}-r{RECIPE}.tar"


def why_not(cache: Path = CACHE) -> str | None:
    """Why the containers tier cannot run here, or None if it can."""
    if sys.platform != "linux":
        return f"podman's containers run on Linux (this is {sys.platform})"
    missing = [exe for exe in ("podman", "runc") if shutil.which(exe) is None]
    if missing:
        return (f"{' and '.join(missing)} not installed (Debian: apt-get install podman runc "
                "debootstrap; .ci/run does it where it runs as root)")
    if podman_compose_exe() is None:
        return "podman-compose not installed (pip install -e '.[test]')"
    if sys.version_info[:2] != (3, 11):
        return (f"the wheelhouse is built by this Python ({platform.python_version()}) for "
                f"the base image's (Debian {SUITE}: 3.11)")
    if not base_tarball(cache).exists():
        if system_exe("debootstrap") is None or system_exe("chroot") is None:
            return ("debootstrap not installed (it makes the base image; apt-get install "
                    "debootstrap)")
        if _UID != 0:
            return "debootstrap and chroot need root to make the base image"
    info = run_checked(["podman", "info"], 120, env=podman_env(cache), check=False)
    if info.returncode != 0:
        return f"podman info failed: {_tail(info.stderr, 3)}"
    return None


@dataclass(frozen=True)
class Podman:
    """Podman and podman-compose, with the tier's store and config."""

    env: dict[str, str]
    compose_exe: str

    @classmethod
    def here(cls) -> Podman:
        exe = podman_compose_exe()
        assert exe is not None, why_not()
        return cls(env=podman_env(), compose_exe=exe)

    def run(self, *args: str, timeout_s: float = 120, check: bool = True,
            cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
        return run_checked(["podman", *args], timeout_s, env=self.env, cwd=cwd, check=check)

    def compose(self, project: str, files: Sequence[str], *args: str, cwd: Path,
                timeout_s: float = 300, check: bool = True) -> subprocess.CompletedProcess[str]:
        cmd = [self.compose_exe, "-p", project]
        for f in files:
            cmd += ["-f", f]
        return run_checked([*cmd, *args], timeout_s, env=self.env, cwd=cwd, check=check)

    def image_exists(self, tag: str) -> bool:
        return self.run("image", "exists", tag, check=False).returncode == 0
