"""The project's image, built offline: a Debian base from debootstrap, the dependencies
from a wheelhouse, the project from the Dockerfile (tests/containers/podman.py says why).

A cached artefact is made beside its final name and renamed into place, so an
interrupted run leaves no half-made one to be taken for whole.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import sys
import tomllib
from pathlib import Path

from tests.containers.podman import (
    BASE_PACKAGES,
    CACHE,
    IMAGE,
    RECIPE,
    ROOT,
    SUITE,
    Podman,
    base_tarball,
    run_checked,
    system_exe,
)

#: apt-get in the chroot: no recommends, no cache left in the image.
_CHROOT_APT = ("apt-get update -qq && apt-get install -y -qq --no-install-recommends "
               + " ".join(BASE_PACKAGES)
               + " && apt-get clean && rm -rf /var/lib/apt/lists/*")


def make_base_tarball(tar: Path) -> Path:
    """A minimal Debian ``SUITE`` with ``BASE_PACKAGES``, as a root file system tarball.

    ``SWARM_DEBIAN_MIRROR`` names another mirror than debootstrap's default."""
    rootfs = tar.with_suffix(".rootfs")
    shutil.rmtree(rootfs, ignore_errors=True)
    mirror = [os.environ["SWARM_DEBIAN_MIRROR"]] if os.environ.get("SWARM_DEBIAN_MIRROR") else []
    try:
        run_checked([str(system_exe("debootstrap")), "--variant=minbase", SUITE, str(rootfs),
                     *mirror], 1200)
        run_checked([str(system_exe("chroot")), str(rootfs), "/usr/bin/env", "-i",
                     "PATH=/usr/sbin:/usr/bin:/sbin:/bin",
                     "DEBIAN_FRONTEND=noninteractive", "sh", "-c", _CHROOT_APT], 900)
        partial = tar.with_suffix(".partial")
        run_checked(["tar", "--numeric-owner", "--exclude=./dev/*", "--exclude=./proc/*",
                     "--exclude=./sys/*", "-C", str(rootfs), "-cf", str(partial), "."], 300)
        partial.rename(tar)
    finally:
        shutil.rmtree(rootfs, ignore_errors=True)
    return tar


def base_image(podman: Podman, cache: Path = CACHE) -> str:
    """The base image's tag in the tier's store, imported from the cached tarball (made
    first if there is none)."""
    tar = base_tarball(cache)
    tag = f"localhost/swarm-base:{tar.stem.removeprefix('base-')}"
    if not podman.image_exists(tag):
        if not tar.exists():
            make_base_tarball(tar)
        podman.run("import", "--change", 'CMD ["/bin/bash"]', str(tar), tag, timeout_s=300)
    return tag


def dependencies() -> list[str]:
    """What ``pip install .`` needs besides the project: its dependencies and the build
    backend (pip builds the project in isolation, from the wheelhouse too)."""
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return [*meta["project"]["dependencies"], *meta["build-system"]["requires"]]


def wheelhouse_key(deps: list[str]) -> str:
    text = "\n".join([*deps, sys.implementation.cache_tag, platform.machine(), f"r{RECIPE}"])
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def wheelhouse(cache: Path = CACHE) -> Path:
    """A folder of wheels of everything :func:`dependencies` names, for this Python and
    platform (the image's Python is the same minor version: ``why_not`` checks)."""
    deps = dependencies()
    folder = cache / f"wheels-{wheelhouse_key(deps)}"
    if not folder.exists():
        partial = folder.with_suffix(".partial")
        shutil.rmtree(partial, ignore_errors=True)
        run_checked([sys.executable, "-m", "pip", "wheel", "--quiet", "--wheel-dir", str(partial),
              *deps], 900)
        partial.rename(folder)
    return folder


def build_image(podman: Podman, base: str, wheels: Path) -> str:
    """The repository's Dockerfile built on ``base`` with the wheelhouse, no index, no
    pull: tagged :data:`IMAGE`. Layers are cached in the tier's store."""
    podman.run("build", "--pull=never", "--build-arg", f"BASE={base}",
               "--build-arg", "PIP_OPTIONS=--no-index --find-links /wheels",
               "--volume", f"{wheels}:/wheels:ro", "--tag", IMAGE,
               "--file", str(ROOT / "Dockerfile"), str(ROOT), timeout_s=900)
    # the images an earlier build left untagged (a few hundred MB each); the layers
    # of this one stay, as the next build's cache
    podman.run("image", "prune", "--force", timeout_s=300)
    return IMAGE


def swarm_image(podman: Podman) -> str:
    return build_image(podman, base_image(podman), wheelhouse())

