"""Pacing: simulated time at ``rate`` × wall time (``--rate``), for world and the
in-process run alike."""

from __future__ import annotations

import time


class Pacer:
    """Sleeps after a tick until wall time has caught up with simulated time / ``rate``
    (None or 0: never sleeps). Wall time counts from :meth:`restart` (or creation)."""

    def __init__(self, rate: float | None) -> None:
        self.rate = rate
        self.wall0 = time.monotonic()

    def restart(self) -> None:
        """Count wall time from now (e.g. from tick 0, once start-up is over)."""
        self.wall0 = time.monotonic()

    def __call__(self, sim_t: float) -> None:
        """Sleep until ``sim_t`` (s) / rate of wall time has passed since the start."""
        if self.rate:
            ahead = sim_t / self.rate - (time.monotonic() - self.wall0)
            if ahead > 0:
                time.sleep(ahead)
