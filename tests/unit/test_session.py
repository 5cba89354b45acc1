"""The zenoh session every process opens: shared memory stays off."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: Run in a fresh process, so that no other test's sessions count: a router and two
#: clients of open_session, 20 puts of 8 KB from one client to the other; prints
#: what arrived and the names of the process's threads.
PROBE = """
import json, os, time
import zenoh
from swarm.bus.session import free_tcp_port, open_session
endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
got = []
with open_session("router", listen=[endpoint]), \\
        open_session("client", connect=[endpoint]) as a, \\
        open_session("client", connect=[endpoint]) as b:
    sub = b.declare_subscriber("test/shm", lambda s: got.append(s.payload.to_bytes()))
    time.sleep(0.5)
    payload = os.urandom(8 * 1024)
    for _ in range(20):  # zenoh sets its pool up lazily, after a first large put
        a.put("test/shm", payload, congestion_control=zenoh.CongestionControl.BLOCK)
        time.sleep(0.05)
    deadline = time.monotonic() + 10
    while len(got) < 20 and time.monotonic() < deadline:
        time.sleep(0.05)
    names = [open(f"/proc/self/task/{t}/comm").read().strip()
             for t in os.listdir("/proc/self/task")]
    sub.undeclare()
print(json.dumps({"intact": got == [payload] * 20, "threads": names}))
"""


def test_a_large_put_goes_over_the_link_not_zenohs_shared_memory():
    """zenoh 1.x puts a payload of ≥ 3 KB (a clock of 128 followers) into a shared pool
    and starts watchdog threads for it; with SHARED_MEMORY off neither happens (the
    lockstep at 128 followers was 12–16 % faster without it). Checked to fail with
    SHARED_MEMORY on."""
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                         cwd=ROOT, timeout=60, check=True)
    probe = json.loads(out.stdout.strip().splitlines()[-1])
    assert probe["intact"]
    assert not [name for name in probe["threads"] if name.startswith("Watchdog")]
