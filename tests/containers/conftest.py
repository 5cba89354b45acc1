"""The containers tier's podman and image, made once a session; skipped, with the
reason, where podman cannot run (tests/containers/podman.py: why_not)."""

from __future__ import annotations

import pytest

from tests.containers.image import swarm_image
from tests.containers.podman import Podman, why_not


@pytest.fixture(scope="session")
def podman() -> Podman:
    reason = why_not()
    if reason is not None:
        pytest.skip(f"containers tier: {reason}")
    return Podman.here()


@pytest.fixture(scope="session")
def image(podman: Podman) -> str:
    """The Dockerfile's image, built offline, tagged as the compose files ask for it."""
    return swarm_image(podman)
