"""The forkserver of swarm up's nodes: started before anything else only for a
distributed ``swarm up``."""

from __future__ import annotations

import subprocess
import sys

import pytest

from swarm.runner.nodeserver import wanted
from tests.tiers import liveness_s


@pytest.mark.parametrize(("argv", "expected"), [
    (["up", "c.toml"], True),
    (["up", "c.toml", "--rate", "2"], True),
    (["up", "c.toml", "--in-process"], False),
    (["up", "--in-proc", "c.toml"], False),
    (["up", "c.toml", "--insecure"], True),
    (["log", "info", "run.mcap"], False),
    ([], False),
])
def test_the_forkserver_is_started_early_only_for_a_distributed_up(argv, expected):
    assert wanted(argv) is expected


#: A process that adopts its orphans (a subreaper, as a service manager or a
#: container's init is) starts a middle process that forks a node and exits at once.
#: The node, adopted by the subreaper rather than by init, checks for its parent:
#: prints what ``exit_with_parent`` made of it, with the middle pid, with none, and
#: with the parent it has now.
ADOPTED = """
import ctypes, os, sys, time
from swarm.nodes.base import NodeStopped, exit_with_parent
ctypes.CDLL("libc.so.6", use_errno=True).prctl(36, 1)  # PR_SET_CHILD_SUBREAPER
r, w = os.pipe()
if os.fork() == 0:
    middle = os.getpid()
    if os.fork() == 0:
        while os.getppid() == middle:
            time.sleep(0.01)
        said = []
        for parent in (middle, None, os.getppid()):
            try:
                exit_with_parent(parent)
                said.append("running")
            except NodeStopped:
                said.append("stopped")
        os.write(w, " ".join(said).encode())
        os._exit(0)
    os._exit(0)
os.close(w)
print(os.read(r, 100).decode())
while True:
    try:
        os.wait()
    except ChildProcessError:
        break
"""


@pytest.mark.integration
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux's prctl")
def test_a_node_whose_parent_died_before_it_asked_for_the_signal_stops_under_a_subreaper():
    out = subprocess.run([sys.executable, "-c", ADOPTED], capture_output=True, text=True,
                         timeout=liveness_s(60), check=True).stdout.split()
    # by pid the death is seen; by "adopted by init" it is not, under a subreaper
    assert out == ["stopped", "running", "running"]


@pytest.mark.integration
def test_the_forkserver_reads_the_launchers_pid_and_its_folder_where_they_are_put():
    """(In a process of its own: importing the guard arms the parent-death signal.)"""
    check = ("import swarm.nodes.forkserver_guard as g, swarm.runner.nodeserver as n; "
             "assert g.LAUNCHER_PID_ENV == n.LAUNCHER_PID_ENV and g.FOLDER_ENV == n.FOLDER_ENV")
    subprocess.run([sys.executable, "-c", check], check=True, timeout=liveness_s(60))


def test_a_socket_folder_is_tmpdir_while_a_socket_path_fits_under_it(short_tmp):
    from swarm.runner import nodeserver
    assert nodeserver.socket_temp_dir(str(short_tmp)) == str(short_tmp)
    long = "/" + "t" * (nodeserver.UNIX_PATH_MAX - nodeserver.SOCKET_NAME_BYTES)
    assert nodeserver.socket_temp_dir(long, fallback=str(short_tmp)) == str(short_tmp)


def test_a_tmpdir_too_long_with_no_writable_fallback_is_one_line_naming_both(tmp_path):
    from swarm.runner import nodeserver
    long = "/" + "t" * 100
    with pytest.raises(nodeserver.TempDirTooLong) as err:
        nodeserver.socket_temp_dir(long, fallback=str(tmp_path / "absent"))
    assert str(err.value) == (
        f"TMPDIR: '{long}' is too long for the forkserver's Unix socket (101 bytes; at "
        f"most 67), and {tmp_path / 'absent'} is not writable: set TMPDIR to a shorter "
        "folder")
    assert "\n" not in str(err.value)


def test_the_forkservers_usage_exit_is_the_command_lines():
    from swarm import cli
    from swarm.runner import nodeserver
    assert nodeserver.EXIT_USAGE == cli.EXIT_USAGE
