"""The run's bus: the embedded zenoh router (or a client of ``--connect``) and how the
processes the launcher starts reach it.

Plain runs listen on TCP loopback (or ``--listen``), and with ``--local-transport
unix`` on a Unix socket in a folder only the user can open; ``--secure`` runs on
``tls/`` only, behind the run's ACL, with a CA and an identity per process made in
``RUN_DIR/secrets`` (:func:`prepare_secrets`). With ``--topology direct`` world also
gets an endpoint of its own for the lockstep's direct links (:attr:`Bus.world_link`).
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from swarm.bus.security import run_roles, write_configs
from swarm.bus.session import (
    ReservedPort,
    open_session,
    unix_socket_endpoint,
    with_shared_memory_setting,
    zenoh_reason,
)
from swarm.runner.options import UpOptions, endpoint_host
from swarm.runner.outputs import RunContext


@dataclass
class Bus:
    """The launcher's session and how the others reach it: ``endpoint`` (what
    ``run.json`` gives, for ``--connect``, ``swarm join`` and ``swarm view``),
    ``local`` (what the processes the launcher starts connect to), the secrets folder."""

    session: zenoh.Session
    endpoint: str
    local: str
    secrets: Path | None = None
    socket_dir: Path | None = None
    world_link: str | None = None  # world's endpoint for direct links, if any
    #: The ports chosen here, held until the run ends (world binds its own later)
    reserved: list[ReservedPort] = field(default_factory=list)

    def close(self) -> None:
        """Close the session, give the ports back, remove the Unix socket's folder."""
        self.session.close()
        for port in self.reserved:
            port.close()
        if self.socket_dir is not None:
            shutil.rmtree(self.socket_dir, ignore_errors=True)


def open_router(opts: UpOptions, ctx: RunContext,
                pools: Mapping[str, tuple[str, ...]] | None = None) -> Bus:
    """A client of ``--connect``, else the embedded router (with ``--secure``: on
    ``tls/`` only, behind the run's ACL; without, on TCP and, with
    ``--local-transport unix``, also on a Unix socket in a folder private to the
    user, for the processes it starts).

    With the embedded router of a plain run and ``--topology direct`` (the
    default), world gets an endpoint of its own on TCP loopback, for the direct
    links of the lockstep (:attr:`Bus.world_link`). ``pools``: the run's pools of
    followers (name -> robots), each an identity of a ``--secure`` run."""
    if opts.connect:
        return Bus(open_session("client", connect=[opts.connect]), opts.connect, opts.connect)
    reserved: list[ReservedPort] = []
    try:
        return _open_embedded_router(opts, ctx, reserved, pools or {})
    except BaseException:
        for port in reserved:
            port.close()
        raise


def _open_embedded_router(opts: UpOptions, ctx: RunContext, reserved: list[ReservedPort],
                          pools: Mapping[str, tuple[str, ...]]) -> Bus:
    """:func:`open_router` without ``--connect``; the ports it picks are added to
    ``reserved`` as it picks them (:class:`ReservedPort`: no other process can take
    one before its listener is up, world's included, which binds only once forked)."""
    def pick(protocol: str) -> str:
        reserved.append(ReservedPort())
        return reserved[-1].endpoint(protocol)

    if opts.secure:
        endpoint = opts.listen or pick("tls")
        secrets = prepare_secrets(ctx, endpoint, opts.force, pools)
        session = zenoh.open(with_shared_memory_setting(
            zenoh.Config.from_file(str(secrets / "router.json5"))))
        return Bus(session, endpoint, endpoint, secrets, reserved=reserved)
    # world's own endpoint is TCP on loopback on either local transport: a frozen
    # controller's Unix socket fills within seconds and would hold world's puts up
    world = pick("tcp") if opts.topology == "direct" else None
    if opts.local_transport == "unix":
        socket_dir = Path(tempfile.mkdtemp(prefix="swarm-"))
        local = unix_socket_endpoint(socket_dir)
        if local is not None:
            # no TCP listener of the router unless --listen asks for one: the user's
            # own swarm join, swarm view and --connect reach the run on the socket,
            # which no other user can open (docs/security.md)
            endpoint = opts.listen or local
            try:
                session = open_session("router", listen=list(dict.fromkeys([endpoint,
                                                                            local])))
            except BaseException:
                shutil.rmtree(socket_dir, ignore_errors=True)
                raise
            return Bus(session, endpoint, local, socket_dir=socket_dir, world_link=world,
                       reserved=reserved)
        socket_dir.rmdir()  # its path is too long for a socket: TCP for everyone
    endpoint = opts.listen or pick("tcp")
    return Bus(open_session("router", listen=[endpoint]), endpoint, endpoint,
               world_link=world, reserved=reserved)


def router_error(opts: UpOptions, exc: zenoh.ZError) -> str:
    """Why the run's bus could not be opened, as the flag that chose its endpoint."""
    if opts.connect:
        return f"--connect: cannot reach a zenoh router at {opts.connect}: {zenoh_reason(exc)}"
    if opts.listen:
        return f"--listen: cannot listen on {opts.listen}: {zenoh_reason(exc)}"
    return f"cannot open the run's zenoh router: {zenoh_reason(exc)}"


def prepare_secrets(ctx: RunContext, endpoint: str, force: bool,
                    pools: Mapping[str, tuple[str, ...]] | None = None) -> Path:
    """``RUN_DIR/secrets``: the run's CA, an identity and a zenoh config per process
    (every follower's, each pool's of ``pools``, and JOINERS spare joiner identities
    ``jN``), the router's config with the ACL."""
    roles = run_roles([*ctx.scenario.follower_ids, *ctx.scenario.scheduled_join_ids],
                      pools=pools)
    secrets = ctx.out_dir / "secrets"
    if force and secrets.exists():
        shutil.rmtree(secrets)  # an earlier run's: its CA is of no use to this one
    hosts = sorted({endpoint_host(endpoint), "127.0.0.1", "localhost"})
    from swarm.bus.identities import make_identities  # only --secure pays for cryptography
    make_identities(secrets, list(roles), hosts=hosts)
    write_configs(secrets, endpoint, roles, ctx.run_id, pools)
    return secrets
