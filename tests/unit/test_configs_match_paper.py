import pytest

from swarm.config import Config, load_config
from tests.conftest import CONFIGS, EXPERIMENTS


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_config_transcribes_the_paper(name, paper_experiments):
    e = paper_experiments[name]
    cfg = load_config(CONFIGS / f"{name}.toml")
    assert cfg.leader.start == e["leader_start"]
    assert cfg.leader.goal == e["goal"]
    assert cfg.world.obstacles == e["obstacles"]
    assert [f.start for f in cfg.followers] == e["follower_start"]
    assert [f.d for f in cfg.followers] == e["d"]
    assert [f.phi for f in cfg.followers] == e["phi"]
    assert cfg.paper.final_leader == e["paper_final_leader"]
    assert cfg.paper.final_followers == e["paper_final_followers"]
    assert cfg.paper.duration_s == e["paper_duration_s"]


def test_defaults_file_documents_the_schema_defaults():
    """configs/defaults.toml spells out every default; it must not drift from the code."""
    cfg = load_config(CONFIGS / "defaults.toml")
    for section in ("sim", "world", "planner", "apf", "laws", "faults", "metrics", "log"):
        documented = getattr(cfg, section).model_dump()
        schema = type(getattr(cfg, section))().model_dump()
        if section == "world":
            documented.pop("obstacles")
            schema.pop("obstacles")
        assert documented == schema, section
    fields = Config.model_fields["leader"].annotation.model_fields
    for key, value in cfg.leader.model_dump().items():
        if key not in ("start", "goal"):
            assert value == fields[key].default, key
