"""Pacing: simulated time at ``rate`` × wall time (``--rate``), for world and the
in-process run alike."""

from __future__ import annotations

import time


class Pacer:
    """Sleeps after a tick until wall time has caught up with simulated time / ``rate``
    (None or 0: never sleeps). Wall time counts from :meth:`restart` (or creation),
    simulated time from the time given to it (a fork's first tick: 0 otherwise)."""

    def __init__(self, rate: float | None, sim_t0: float = 0.0) -> None:
        self.rate = rate
        self.wall0 = time.monotonic()
        self.sim_t0 = sim_t0

    def restart(self, sim_t0: float = 0.0) -> None:
        """Count wall time from now (e.g. from tick 0, once start-up is over), and
        simulated time from ``sim_t0`` (s)."""
        self.wall0 = time.monotonic()
        self.sim_t0 = sim_t0

    def __call__(self, sim_t: float) -> None:
        """Sleep until (``sim_t`` − the start's) / rate of wall time has passed since the
        start (s)."""
        if self.rate:
            ahead = (sim_t - self.sim_t0) / self.rate - (time.monotonic() - self.wall0)
            if ahead > 0:
                time.sleep(ahead)
