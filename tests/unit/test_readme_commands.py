"""The README's command table ("Using it") names every command of the CLI, and only
commands (and flags) that exist.

The parser is the one ``swarm.cli.main`` builds (``build_parser``); a command is a
path of subcommands down to one that takes none: ``up``, ``log export``, ...
"""

from __future__ import annotations

import re

from tests.unit.docblocks import ROOT, subcommands, swarm_parser, swarm_problems

README = ROOT / "README.md"
ROW = re.compile(r"^\|\s*`(swarm\s[^`]*)`\s*\|")


def table_rows(readme: str) -> list[str]:
    """The command of each row of the "Using it" section's table."""
    section = readme.split("\n## Using it\n", 1)[1].split("\n## ", 1)[0]
    return [m[1] for line in section.splitlines() if (m := ROW.match(line))]


def row_words(row: str) -> list[str]:
    """A row's words without the table's notation (``[-o FILE]``, ``(a \\| b)``)."""
    words = [w.strip("[](){}") for w in row.replace("\\|", " ").split()[1:]]
    return [w.strip("'\"") for w in words if w]


def cli_commands() -> set[tuple[str, ...]]:
    """Every command of the CLI, as its path of subcommands."""
    found: set[tuple[str, ...]] = set()

    def walk(parser, path: tuple[str, ...]) -> None:  # type: ignore[no-untyped-def]
        subs = subcommands(parser)
        if not subs:
            found.add(path)
        for name, child in subs.items():
            walk(child, (*path, name))

    walk(swarm_parser(), ())
    return found


def named(row: str) -> tuple[str, ...]:
    """The command a row names: its leading words that are subcommands."""
    parser = swarm_parser()
    path: tuple[str, ...] = ()
    for word in row_words(row):
        subs = subcommands(parser)
        if word not in subs:
            break
        parser, path = subs[word], (*path, word)
    return path


def missing_commands(readme: str) -> list[str]:
    listed = {named(r) for r in table_rows(readme)}
    return sorted(" ".join(("swarm", *c)) for c in cli_commands() - listed)


def bad_rows(readme: str) -> list[str]:
    return [f"{row}: {problem}" for row in table_rows(readme)
            for problem in swarm_problems(row_words(row))]


def test_every_command_of_the_cli_has_a_row():
    missing = missing_commands(README.read_text(encoding="utf-8"))
    assert not missing, f"README.md's command table does not name: {', '.join(missing)}"


def test_every_row_names_a_command_and_flags_that_exist():
    bad = bad_rows(README.read_text(encoding="utf-8"))
    assert not bad, "README.md's command table:\n" + "\n".join(bad)


def test_the_walk_finds_every_command_and_log_s_own():
    commands = cli_commands()
    assert {("up",), ("join",), ("sweep",), ("node",), ("secrets",), ("scenario",),
            ("router",), ("view",)} <= commands
    assert {c[1] for c in commands if c[0] == "log"} == \
        {"info", "cat", "plot", "view", "serve", "recover", "export", "verify", "diff"}


def test_a_row_left_out_or_made_up_is_named():
    readme = README.read_text(encoding="utf-8")
    row = next(line for line in readme.splitlines() if line.startswith("| `swarm log export"))
    assert missing_commands(readme.replace(row + "\n", "")) == ["swarm log export"]
    planted = readme.replace(row, row + "\n| `swarm log exprt FILE` | x |\n"
                                        "| `swarm up CONFIG --sped 2` | x |\n"
                                        "| `swarm scenario ring --followers N` | x |")
    expected = ["swarm log exprt FILE: swarm log: no subcommand 'exprt'",
                "swarm up CONFIG --sped 2: swarm up: no option --sped",
                "swarm scenario ring --followers N: swarm scenario: 'ring' is not one of"]
    said = bad_rows(planted)
    assert [s[:len(e)] for s, e in zip(said, expected, strict=True)] == expected


def test_a_commands_own_parser_reads_its_line_as_the_whole_parser_does():
    """``swarm CMD …`` is parsed by CMD's parser alone (``parser_for``: the other
    commands' modules are not imported for it); it reads every command's line as the
    parser of all the commands does, and a line that names no command gets that one."""
    from swarm.cli import COMMANDS, build_parser, glue_negative_values, parser_for
    whole = build_parser()
    lines = {"up": ["up", "configs/exp7.toml", "--rate", "2", "--set", "sim.dt=0.1"],
             "sweep": ["sweep", "c.toml", "--set", "sim.dt=0.05,0.1", "--seeds", "3"],
             "join": ["join", "runs/r1", "--start", "-2.5,3.5,0", "--d", "1.5"],
             "log": ["log", "info", "run.mcap"],
             "node": ["node", "world", "c.toml", "--run", "r1", "--rate", "4"],
             "scenario": ["scenario", "grid", "--followers", "8", "-o", "g.toml"],
             "law": ["law", "list"], "replay": ["replay", "run.mcap", "--robot", "f1"]}
    assert set(lines) <= set(COMMANDS)
    for name, line in lines.items():
        line = glue_negative_values(line)
        assert vars(parser_for(line).parse_args(line)) == vars(whole.parse_args(line)), name
    for line in (["--version"], [], ["bogus"]):
        assert subcommands(parser_for(line)).keys() == subcommands(whole).keys()
    assert list(subcommands(parser_for(["up", "x.toml"]))) == ["up"]
