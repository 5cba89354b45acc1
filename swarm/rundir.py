"""Where a run's files go: ``--out DIR`` or ``runs/<config name>-<timestamp>/``."""

from __future__ import annotations

import time
from pathlib import Path


def default_run_dir(name: str) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{name}-{stamp}"
    candidate, n = base, 1
    while candidate.exists():
        n += 1
        candidate = base.with_name(f"{base.name}-{n}")
    return candidate


def resolve_run_dir(out: str | None, name: str) -> Path:
    return Path(out) if out else default_run_dir(name)
