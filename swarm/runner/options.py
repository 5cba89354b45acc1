"""The typed options of ``swarm up`` (the command line builds them; the run reads them)."""

from __future__ import annotations

import contextlib
import ipaddress
import math
import os
from dataclasses import dataclass
from pathlib import Path

from swarm.config import ConfigError


@dataclass(frozen=True)
class UpOptions:
    """How to run a config.

    ``rate``: real-time factor (None: as fast as the lockstep allows);
    ``connect``: an existing router instead of the embedded one, which listens
    on ``listen`` (default: a free port on 127.0.0.1); ``hold_open_s``: the run
    does not end before this simulated time (for joins); ``restart``: restart a
    controller or the planner that dies (at most MAX_RESTARTS times each);
    ``foxglove``: (host, port) of a Foxglove WebSocket server fed live from the run;
    ``local_transport``: how the processes the launcher starts reach its embedded
    router (``unix``: a Unix socket of the run, ``tcp``: the endpoint others use);
    ``topology``: ``direct``, world and the controllers it starts also link to each
    other, so the lockstep's clock and commands skip the router (a plain run with the
    embedded router only); ``star``, every message goes through the router;
    ``external``: followers whose controller the launcher does not start (someone
    else's process drives each: world waits for its token as for the others');
    ``robots_per_process``: followers per process (``swarm.runner.pools``; 1: each its
    own).
    """

    config_path: str
    in_process: bool = False
    out: str | None = None
    rate: float | None = None
    connect: str | None = None
    listen: str | None = None
    record: bool = True
    hold_open_s: float = 0.0
    restart: bool = False
    force: bool = False
    secure: bool = False
    insecure: bool = False
    foxglove: tuple[str, int] | None = None
    local_transport: str = "tcp"
    topology: str = "direct"
    external: tuple[str, ...] = ()
    robots_per_process: int = 1


def parse_rate(text: str) -> float | None:
    """``--rate``: ``max`` (None) or a number > 0."""
    if text == "max":
        return None
    try:
        rate = float(text)
    except ValueError:
        rate = -1.0
    if not rate > 0 or not math.isfinite(rate):
        raise ConfigError(f"--rate: must be 'max' or a number > 0 (got {text!r})")
    return rate


def parse_external(values: list[str] | None) -> tuple[str, ...]:
    """``--external ID`` (repeated, or ``ID,ID``): the followers, each once, in order."""
    out: list[str] = []
    for value in values or ():
        for robot in value.split(","):
            robot = robot.strip()
            if not robot:
                raise ConfigError(f"--external: an empty robot id (got {value!r})")
            if robot not in out:
                out.append(robot)
    return tuple(out)


def check_external(external: tuple[str, ...], followers: list[str], in_process: bool) -> None:
    """Each ``--external`` robot is a follower of the config (or of a scheduled join),
    and the run is distributed."""
    for robot in external:
        if robot not in followers:
            raise ConfigError(f"--external: {robot!r} is no follower of the config (it "
                              f"has: {', '.join(followers) or 'none'})")
    if external and in_process:
        raise ConfigError("--external: a distributed run's flag (its follower is a process "
                          "of someone else's), not --in-process")


def parse_restart(text: str) -> bool:
    """``--restart``: ``no`` or ``on-failure``."""
    if text not in ("no", "on-failure"):
        raise ConfigError(f"--restart: must be 'no' or 'on-failure' (got {text!r})")
    return text == "on-failure"


#: What makes a folder a run's: any of these in it.
RUN_FILES = ("result.json", "run.mcap", "config.toml", "run.json")


#: Everything else a run may leave in its folder (a distributed one, a secure one):
#: with ``--force`` onto an earlier run it goes, so no earlier run's file is left
#: beside the new run's (an in-process run over a distributed one kept its logs/ and
#: pids.json). Only files a run writes are removed, never a folder whole.
RUN_LEFTOVERS = ("pids.json", "outcome.json")
#: (folder, the files a run writes in it): emptied of those, removed if then empty.
RUN_FOLDERS = (("logs", ("*.log", "*.rejected.json")),
               ("secrets/issued", ("*",)), ("secrets/returned", ("*",)),
               ("secrets", ("*.pem", "*.key", "*.json5", "joiners.json")))


def check_out_dir(out: Path, force: bool) -> None:
    """``--out`` must be a folder that can be made, and onto an earlier run is refused
    unless ``--force``. Nothing is written here (see :func:`clear_earlier_run`)."""
    for folder in (out, *out.parents):
        if folder.exists() or folder.is_symlink():
            if not folder.is_dir():
                what = "is" if folder == out else f"is under {folder}, which is"
                raise ConfigError(f"--out: {out} {what} not a folder")
            if not os.access(folder, os.W_OK | os.X_OK):
                raise ConfigError(f"--out: cannot write in {folder}")
            break
    found = [f for f in RUN_FILES if (out / f).exists()]
    if found and not force:
        raise ConfigError(f"--out: {out} holds an earlier run ({', '.join(found)}); "
                          "give --force to overwrite it, or another folder")


def clear_earlier_run(out: Path) -> None:
    """Remove what an earlier run left in ``out`` (``--force``), if ``out`` holds one
    (:data:`RUN_FILES`): its files, and its folders once emptied of its files. A
    folder that holds no run is left as it is, and so is any file of someone else's."""
    if not any((out / f).exists() for f in RUN_FILES):
        return
    for name in (*RUN_FILES, *RUN_LEFTOVERS):
        path = out / name
        if path.is_file() or path.is_symlink():
            path.unlink()
    for name, patterns in RUN_FOLDERS:
        folder = out / name
        if not folder.is_dir() or folder.is_symlink():
            continue
        for pattern in patterns:
            for path in folder.glob(pattern):
                if path.is_file() or path.is_symlink():
                    path.unlink()
        with contextlib.suppress(OSError):
            folder.rmdir()  # only if nothing else is in it


def endpoint_host(endpoint: str) -> str:
    """The host of a zenoh endpoint ``proto/host:port`` (``[v6]`` without brackets)."""
    _proto, _, address = endpoint.partition("/")
    host = address.rsplit(":", 1)[0] if ":" in address else address
    return host[1:-1] if host.startswith("[") and host.endswith("]") else host


def is_loopback(endpoint: str) -> bool:
    """Whether only this host can reach ``endpoint`` (127.0.0.0/8, ::1, localhost)."""
    return is_loopback_host(endpoint_host(endpoint))


def is_loopback_host(host: str) -> bool:
    """Whether ``host`` (an address or ``localhost``) is reachable from this host only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a host name: it may resolve to anything


def check_secure(opts: UpOptions) -> None:
    """``--secure`` embeds its own router, on a ``tls/`` endpoint."""
    if not opts.secure:
        return
    if opts.connect:
        raise ConfigError("--secure: the run's router is embedded (it holds the run's ACL); "
                          "--connect cannot be combined with it")
    if opts.in_process:
        raise ConfigError("--secure: an --in-process run has no bus to secure")
    if opts.listen is not None and not opts.listen.startswith("tls/"):
        raise ConfigError(f"--listen: --secure listens on tls/ only (got {opts.listen})")


def check_exposure(listen: str | None, secure: bool, insecure: bool) -> None:
    """An embedded router reachable from other hosts needs ``--secure`` (or ``--insecure``)."""
    if listen is not None and not is_loopback(listen) and not secure and not insecure:
        raise ConfigError(f"--listen: {listen} is reachable from other hosts, and without "
                          "--secure anyone there can drive the robots: add --secure (or "
                          "--insecure to accept that)")


def check_viewer_exposure(host: str, insecure: bool, flag: str) -> None:
    """A Foxglove server on an address other hosts can reach needs ``--insecure``: the
    viewer has no authentication, so anyone who reaches it sees every pose of the run
    (``--secure`` protects the bus, not the viewer's WebSocket)."""
    if not is_loopback_host(host) and not insecure:
        raise ConfigError(f"{flag}: {host} is reachable from other hosts, and the Foxglove "
                          "viewer has no authentication: anyone there would see every pose "
                          "of the run. Serve it on 127.0.0.1 (and tunnel, e.g. ssh -L), or "
                          "add --insecure to accept that")


def parse_hold_open(value: float) -> float:
    """``--wait-for-joins``: simulated seconds >= 0."""
    if not value >= 0:
        raise ConfigError(f"--wait-for-joins: must be >= 0 (got {value})")
    return value


def parse_foxglove(text: str) -> tuple[str, int]:
    """``--foxglove [HOST:]PORT``: (host, port); the host defaults to 127.0.0.1."""
    host, _, port_text = text.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    try:
        port = int(port_text)
    except ValueError:
        port = -1
    if not 0 < port < 65536:
        raise ConfigError(f"--foxglove: want [HOST:]PORT with a port 1..65535 (got {text!r})")
    return host or "127.0.0.1", port


def check_port_free(host: str, port: int, flag: str = "--foxglove") -> None:
    """Refuse before anything starts when ``host:port`` cannot be listened on."""
    import socket

    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except OSError as exc:
        raise ConfigError(f"{flag}: {host}: {exc}") from None
    family, _, _, _, address = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(address)
        except OSError as exc:
            raise ConfigError(f"{flag}: cannot listen on {host}:{port}: {exc.strerror}") from None
