"""The optional extras stay optional: the core install pulls none of their packages, and
each extra the code names (in its one-line error) is one pyproject defines."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from swarm.logs.export import FORMATS

PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"
#: Packages of an optional extra (or of a later one: the RL environment's).
OPTIONAL = {"pyarrow", "pandas", "rosbags", "mcap-ros2-support", "pettingzoo", "gymnasium"}


def name_of(requirement: str) -> str:
    """``"pyarrow>=16"`` -> ``pyarrow`` (PEP 503 normalised)."""
    name = re.match(r"[A-Za-z0-9][A-Za-z0-9._-]*", requirement.strip())
    assert name, requirement
    return re.sub(r"[-_.]+", "-", name.group(0)).lower()


def project() -> dict:
    return tomllib.loads(PYPROJECT.read_text())["project"]


def test_the_core_dependencies_have_no_optional_package():
    core = {name_of(r) for r in project()["dependencies"]}
    assert core and not core & OPTIONAL, core & OPTIONAL


def test_every_format_names_an_extra_that_exists_and_the_suite_installs():
    extras = project()["optional-dependencies"]
    for fmt in FORMATS.values():
        if not fmt.needs:
            continue
        packages = {name_of(r) for r in extras[fmt.extra]}
        assert {m.split(".")[0] for m in fmt.needs} <= packages, fmt
    test = " ".join(extras["test"])
    assert "swarm[parquet,ros2]" in test


def test_the_rl_extra_is_the_environments_and_the_suite_installs_it():
    import swarm.env

    extras = project()["optional-dependencies"]
    assert {name_of(r) for r in extras[swarm.env.EXTRA]} == {"pettingzoo", "gymnasium"}
    assert f"swarm[{swarm.env.EXTRA}]" in extras["test"]


def test_the_name_check_sees_a_requirement_with_a_version_and_an_extra():
    assert name_of("mcap_ros2.support[x]>=0.5 ; python_version>'3'") == "mcap-ros2-support"
    assert name_of("PyArrow>=16") == "pyarrow"


#: The only modules of ours that may import an extra's package, each its own extra's.
EXTRA_MODULES = {"swarm/logs/export/parquet.py": {"pyarrow", "pandas"},
                 "swarm/logs/export/ros2.py": {"rosbags"},
                 "swarm/env/parallel.py": {"pettingzoo", "gymnasium"},
                 "swarm/api.py": {"pandas"}}  # Result.to_frame, imported when called


def test_only_a_formats_own_module_imports_its_extra():
    """Every other module, the export package's included, imports without the extras
    (the missing one is then the one-line error of ``--format``, not an ImportError)."""
    from tests.unit.test_layers import imports_of

    root = PYPROJECT.parent
    for path in sorted((root / "swarm").rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        used = {m.split(".")[0].replace("_", "-") for m in imports_of(path)} & \
            (OPTIONAL | {"mcap-ros2"})  # mcap-ros2-support's module
        assert used <= EXTRA_MODULES.get(rel, set()), f"{rel} imports {sorted(used)}"
