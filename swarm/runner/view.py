"""``swarm view RUN_DIR``: serve a running swarm to Foxglove from another terminal.

Reads the run folder's ``run.json`` (the router's endpoint and the run id) and
``config.toml`` (the effective config: map and formation for the scene) and runs
the viewer role in this process, a client of the run's router. The run does not
notice it (:mod:`swarm.nodes.viewer`); it ends with the run, or on Ctrl-C.
"""

from __future__ import annotations

import json
from pathlib import Path

from swarm.config import ConfigError
from swarm.nodes.main import NodeOptions, run_node
from swarm.runner.options import check_port_free, check_viewer_exposure


def view_options(run_dir: Path, host: str, port: int) -> NodeOptions:
    """The viewer node of the run in ``run_dir``, serving on ``host:port``."""
    info_path, config = run_dir / "run.json", run_dir / "config.toml"
    if not info_path.is_file() or not config.is_file():
        raise ConfigError(f"{run_dir}: not the folder of a distributed run (no run.json "
                          "or config.toml)")
    result = run_dir / "result.json"
    if result.is_file() and result.stat().st_mtime >= info_path.stat().st_mtime:
        raise ConfigError(f"{run_dir}: that run is over; `swarm log serve "
                          f"{run_dir / 'run.mcap'}` plays its log")
    try:
        info = json.loads(info_path.read_text(encoding="utf-8"))
        endpoint, run = str(info["endpoint"]), str(info["run_id"])
    except (ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"{info_path}: unreadable ({exc})") from None
    secure = run_dir / "secrets" / "viewer.json5"
    return NodeOptions("viewer", str(config), run, connect=(endpoint,), foxglove_host=host,
                       foxglove_port=port,
                       zenoh_config=str(secure) if info.get("secure") else None)


def view_run(run_dir: Path, host: str, port: int, insecure: bool = False) -> int:
    """Serve the run until it ends; the viewer's exit code (``insecure``: a ``host``
    other hosts can reach is allowed)."""
    check_viewer_exposure(host, insecure, "--host")
    if not 0 < port < 65536:
        raise ConfigError(f"--port: want 1..65535 (got {port})")
    opts = view_options(run_dir, host, port)
    check_port_free(host, port)
    return run_node(opts)
