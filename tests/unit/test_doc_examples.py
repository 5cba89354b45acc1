"""Every code block of the docs is run by a test or marked illustrative.

The convention (markers, languages, where a block runs) is in
:mod:`tests.unit.docblocks`. This tier checks every block's kind, every command
of every shell block against its parser, parses the TOML blocks and runs the
unmarked blocks (cheap ones); ``tests/integration/test_doc_examples.py`` runs
the blocks marked ``integration``.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from tests.unit.docblocks import (
    ROOT,
    RUN_ELSEWHERE,
    Block,
    all_blocks,
    block_command_problems,
    blocks_of,
    commands,
    failure,
    kind_problems,
    pages,
    run_block,
    runs_in_unit_tier,
    swarm_problems,
    workdir,
)

BLOCKS = all_blocks()
UNIT_PAGES = sorted({b.page for b in BLOCKS if runs_in_unit_tier(b)})
TIMEOUT_S = 60.0


def test_every_block_is_of_a_kind_the_tests_can_treat():
    problems = [p for b in BLOCKS for p in kind_problems(b)]
    assert not problems, "\n".join(problems)


def test_every_command_of_a_shell_block_is_one_the_cli_or_script_takes():
    problems = [p for b in BLOCKS for p in block_command_problems(b)]
    assert not problems, "\n".join(problems)


def test_the_toml_blocks_parse():
    for b in BLOCKS:
        if b.language == "toml" and b.marker != "illustrative":
            try:
                tomllib.loads(b.text)
            except tomllib.TOMLDecodeError as exc:
                pytest.fail(f"{b.where}: {exc}")


@pytest.mark.integration  # a block is run by a shell or Python of its own
@pytest.mark.parametrize("page", UNIT_PAGES)
def test_the_unmarked_blocks_of_a_page_run(page, tmp_path):
    cwd = workdir(tmp_path)
    for b in BLOCKS:
        if b.page == page and runs_in_unit_tier(b):
            done = run_block(b, cwd, TIMEOUT_S)
            assert done.returncode == 0, failure(b, done)


def test_what_runs_the_blocks_run_elsewhere_still_does():
    for (page, section), runner in RUN_ELSEWHERE.items():
        assert any(b.page == page and b.section == section for b in BLOCKS), \
            f"{page} has no blocks under {section!r} any more: drop it from RUN_ELSEWHERE"
        script = (ROOT / runner).read_text(encoding="utf-8")
        assert "pip install" in script and "-m pytest" in script, runner


# --- the checks themselves ------------------------------------------------------------

def page(tmp_path: Path, text: str) -> list[Block]:
    (tmp_path / "docs").mkdir(exist_ok=True)
    path = tmp_path / "docs" / "page.md"
    path.write_text(text, encoding="utf-8")
    return blocks_of(path, tmp_path)


def test_a_block_of_no_language_or_an_unknown_one_or_marker_is_refused(tmp_path):
    blocks = page(tmp_path, "# T\n\n```\nx\n```\n\n```js\nx\n```\n\n```sh maybe\nls\n```\n"
                            "\n```js illustrative\nx\n```\n\n```text\nx\n```\n"
                            "\n```toml integration\na = 1\n```\n")
    said = [kind_problems(b) for b in blocks]
    assert ["no language" in p[0] for p in said[:1]] == [True]
    assert "cannot run a 'js' block" in said[1][0]
    assert "unknown marker 'maybe'" in said[2][0]
    assert said[3] == [] and said[4] == []
    assert "nothing to run" in said[5][0]


def test_a_block_that_would_install_or_run_the_suite_is_refused(tmp_path):
    blocks = page(tmp_path, "```sh\n.venv/bin/pip install -e .\n```\n"
                            "```sh\n.venv/bin/python -m pytest tests/unit\n```\n")
    assert all("cannot install packages or run themselves" in kind_problems(b)[0]
               for b in blocks)
    assert not any(runs_in_unit_tier(b) for b in blocks)


def test_blocks_are_read_with_their_section_line_and_indentation(tmp_path):
    blocks = page(tmp_path, "# A\n\n## Quick start\n\n- item\n\n  ```python\n  if True:\n"
                            "      print(1)\n  ```\n")
    (b,) = blocks
    assert (b.page, b.line, b.section, b.language, b.marker) == \
        ("docs/page.md", 7, "Quick start", "python", "")
    assert b.text == "if True:\n    print(1)\n"


def test_the_commands_of_a_script_are_split_as_the_shell_does():
    script = ("FOO=1 swarm up configs/exp1.toml --in-process > out.txt 2>&1 && \\\n"
              "  swarm log info x.mcap | head -3  # a comment\nls -l; cmp a b\n")
    assert commands(script) == [["swarm", "up", "configs/exp1.toml", "--in-process", "2"],
                                ["swarm", "log", "info", "x.mcap"], ["head", "-3"],
                                ["ls", "-l"], ["cmp", "a", "b"]]


@pytest.mark.parametrize(("argv", "expected"), [
    ("swarm log export run.mcap -o run.csv", ""),
    ("swarm up configs/exp7.toml --rate 1 --foxglove 8765 --seed 3", ""),
    ("swarm join RUN_DIR --start -2.5,3.5,0 --slot auto", ""),
    ("swarm node ROLE CONFIG --run RUN --connect EP", ""),
    ("swarm --version", ""),
    ("swarm log exprt run.mcap", "swarm log: no subcommand 'exprt'"),
    ("swarm log", "swarm log: no subcommand given"),
    ("swarm up configs/exp7.toml --no-such-flag", "swarm up: no option --no-such-flag"),
    ("swarm scenario grd --followers 3", "swarm scenario: 'grd' is not one of grid"),
    ("swarm sweep c --latency=0,0.1 --jobz 2", "swarm sweep: no option --jobz"),
])
def test_swarm_commands_are_checked_against_the_cli(argv, expected):
    said = swarm_problems(argv.split()[1:])
    assert [s[:len(expected)] for s in said] == ([expected] if expected else [])


def test_a_script_is_checked_against_its_own_flags(tmp_path):
    blocks = page(tmp_path, "```sh illustrative\n"
                            "python tools/bench/bench_bus.py --followers 4 --repeat 5\n"
                            "python tools/bench/bench_bus.py --folowers 4\n"
                            "python tools/bench/bench_model.py --ticks 3\n"
                            "python tools/bench/no_such.py\n"
                            "python tools/bench/bench_validation.py --runs 3 -- --secure\n"
                            "```\n")
    (b,) = blocks
    assert block_command_problems(b, ROOT) == [
        "docs/page.md:1: tools/bench/bench_bus.py: no option --folowers",
        "docs/page.md:1: tools/bench/bench_model.py: no option --ticks",
        "docs/page.md:1: tools/bench/no_such.py: no such script"]


@pytest.mark.integration
def test_a_failing_block_fails(tmp_path):
    blocks = page(tmp_path, "```sh\necho before\nfalse\necho after\n```\n"
                            "```python\nraise SystemExit(3)\n```\n")
    runs = [run_block(b, tmp_path, TIMEOUT_S) for b in blocks]
    assert [r.returncode for r in runs] == [1, 3]
    assert runs[0].stdout == "before\n"


def test_the_pages_are_the_readmes_and_the_docs():
    names = [p.relative_to(ROOT).as_posix() for p in pages()]
    assert names[:2] == ["README.md", "configs/README.md"]
    assert "docs/benchmarks.md" in names and len(names) > 4
