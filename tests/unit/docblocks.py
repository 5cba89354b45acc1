"""The fenced code blocks of the docs, and how the doc tests treat each.

The pages are ``README.md``, ``configs/README.md`` and ``docs/*.md``. A block's
info string is its language, then at most one marker::

    ```sh                 run by tests/unit/test_doc_examples.py (in the integration
                          tier: a block is a process of its own): it must be
                          cheap (a second or two) and offline
    ```sh integration     run by tests/integration/test_doc_examples.py: it needs a
                          real run (seconds, on loopback)
    ```sh illustrative    never run: long runs, benchmarks, containers, several
                          hosts, a Foxglove window; its commands are still checked

Languages: ``sh``, ``bash`` and ``shell`` (run by ``bash -e -o pipefail``),
``console`` (its ``$ `` lines are the commands), ``python`` (run by this Python),
``toml`` (parsed), ``text`` (a diagram or an output: never run, and needs no
marker). A block of another language or of none fails the unit tier unless it is
illustrative; so does one that would install packages or run the test suite.

Every ``swarm`` and ``python tools/….py`` command of a shell block, illustrative
or not, is checked against its parser: each subcommand exists and each flag is
one that the command takes.

The blocks a tier runs of one page run in their order, in one temporary folder
that holds a copy of ``configs/``, with this virtualenv's ``swarm`` and
``python`` first on PATH: a block may use what an earlier block of its page made.
The integration tier runs a page's unmarked blocks too, before its own where
they come first. The blocks of the README's "Quick start" are the install and
test commands that ``.ci/run`` runs on a clean clone (:data:`RUN_ELSEWHERE`).
"""

from __future__ import annotations

import argparse
import ast
import functools
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SHELL = frozenset({"sh", "bash", "shell", "console"})
RUNNABLE = SHELL | {"python"}
LANGUAGES = RUNNABLE | {"toml", "text"}
MARKERS = ("integration", "illustrative")
#: Blocks that something other than these tests runs: (page, section) -> what runs them.
RUN_ELSEWHERE = {("README.md", "Quick start"): ".ci/run"}
#: What a block the tests run may not do: the suite would install itself or run itself.
NEVER_RUN = re.compile(r"\bpip3? install\b|-m pytest\b|(^|\s)pytest\b|\.ci/run\b")
FENCE = re.compile(r"^(?P<indent> *)(?P<fence>`{3,}|~{3,})(?P<info>[^`]*)$")
HEADING = re.compile(r"^#{1,6}\s+(?P<title>.+?)\s*#*\s*$")
ENV_ASSIGNMENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*=")
NUMBER = re.compile(r"^-\d")


@dataclass(frozen=True)
class Block:
    """One fenced block: its page (relative to the root), the line of its opening
    fence (1-based), the heading it sits under, its language, marker and text."""

    page: str
    line: int
    section: str
    language: str
    words: tuple[str, ...]
    text: str

    @property
    def where(self) -> str:
        return f"{self.page}:{self.line}"

    @property
    def marker(self) -> str:
        return self.words[0] if len(self.words) == 1 and self.words[0] in MARKERS else ""

    @property
    def run_elsewhere(self) -> str | None:
        return RUN_ELSEWHERE.get((self.page, self.section))


def pages(root: Path = ROOT) -> list[Path]:
    """The pages whose blocks the tests read."""
    return [root / "README.md", root / "configs" / "README.md",
            *sorted((root / "docs").glob("*.md"))]


def blocks_of(path: Path, root: Path = ROOT) -> list[Block]:
    """Every fenced block of a Markdown page, in order."""
    page = path.relative_to(root).as_posix()
    lines = path.read_text(encoding="utf-8").splitlines()
    found: list[Block] = []
    section, i = "", 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if m is None:
            if (h := HEADING.match(lines[i])) is not None:
                section = h["title"]
            i += 1
            continue
        fence, indent = m["fence"], len(m["indent"])
        end = next((j for j in range(i + 1, len(lines))
                    if re.fullmatch(rf" *{re.escape(fence[0])}{{{len(fence)},}} *", lines[j])),
                   None)
        if end is None:
            raise ValueError(f"{page}:{i + 1}: a fence that is never closed")
        info = m["info"].split()
        body = "\n".join(line[indent:] if line[:indent].strip() == "" else line
                         for line in lines[i + 1:end])
        found.append(Block(page, i + 1, section, info[0] if info else "", tuple(info[1:]),
                           body + "\n"))
        i = end + 1
    return found


def all_blocks(root: Path = ROOT) -> list[Block]:
    return [b for p in pages(root) for b in blocks_of(p, root)]


def kind_problems(block: Block) -> list[str]:
    """Why the tests could not treat ``block`` (none: they can)."""
    where = block.where
    if block.words and block.marker == "":
        return [f"{where}: unknown marker {' '.join(block.words)!r} (want one of "
                f"{', '.join(MARKERS)})"]
    if block.marker == "illustrative":
        return []
    if block.language == "":
        return [f"{where}: a block with no language: say `text` for a diagram or an "
                "output, or mark it illustrative"]
    if block.language not in LANGUAGES:
        return [f"{where}: the tests cannot run a {block.language!r} block: mark it "
                "illustrative"]
    if block.marker == "integration" and block.language not in RUNNABLE:
        return [f"{where}: a {block.language} block has nothing to run: drop `integration`"]
    if block.language in RUNNABLE and block.run_elsewhere is None \
            and NEVER_RUN.search(block.text):
        return [f"{where}: the tests cannot install packages or run themselves: mark it "
                "illustrative"]
    return []


def runs_in_unit_tier(block: Block) -> bool:
    """An unmarked block of a language that runs (a block the kind check refuses,
    one that would install or run the suite say, is never run)."""
    return (block.language in RUNNABLE and block.marker == "" and block.run_elsewhere is None
            and not kind_problems(block))


def runs_in_integration_tier(block: Block) -> bool:
    return (block.language in RUNNABLE and block.marker == "integration"
            and not kind_problems(block))


# --- the commands of a shell block, checked against their parsers -----------------

def shell_script(block: Block) -> str:
    """The commands of a shell block (a console block's ``$`` lines)."""
    if block.language == "console":
        return "\n".join(line[2:] for line in block.text.splitlines()
                         if line.startswith("$ ")) + "\n"
    return block.text


def commands(script: str) -> list[list[str]]:
    """Each simple command of a script, as its words (no redirections, no
    environment assignments in front)."""
    out: list[list[str]] = []
    for line in script.replace("\\\n", " ").splitlines():
        lex = shlex.shlex(line, posix=True, punctuation_chars=True)
        lex.whitespace_split = True
        lex.commenters = "#"
        current: list[str] = []
        skip_next = False
        for word in lex:
            if skip_next:
                skip_next = False
            elif word and set(word) <= set("();<>|&"):
                if "<" in word or ">" in word:  # a redirection, then its target
                    skip_next = True
                    continue
                out.append(current)
                current = []
            elif not current and ENV_ASSIGNMENT.match(word):
                continue
            else:
                current.append(word)
        out.append(current)
    return [c for c in out if c]


def command_problems(argv: list[str], root: Path = ROOT) -> list[str]:
    """What is wrong with one command of ours (``swarm …``, ``python tools/….py``)."""
    program, rest = Path(argv[0]).name, argv[1:]
    if program == "swarm":
        return swarm_problems(rest)
    if program in ("python", "python3"):
        if rest[:2] == ["-m", "swarm.cli"]:
            return swarm_problems(rest[2:])
        if rest and rest[0].endswith(".py"):
            return script_problems(rest[0], rest[1:], root)
    return []


@functools.cache
def swarm_parser() -> argparse.ArgumentParser:
    """The ``swarm`` command's parser, built as ``swarm.cli.main`` builds it."""
    from swarm.cli import build_parser
    return build_parser()


def subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """A parser's subcommands by name (none: it takes no subcommand)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def is_placeholder(word: str) -> bool:
    """``CONFIG``, ``RUN_DIR``, ``X,Y,THETA``: a value the reader fills in."""
    return not any(c.islower() for c in word)


def swarm_problems(args: list[str]) -> list[str]:
    """Whether ``swarm ARGS`` names subcommands and flags that exist (values unchecked,
    but a literal value of a positional argument with choices must be one of them)."""
    parser, path = swarm_parser(), ["swarm"]
    positionals = 0
    words = iter(glued(args))
    for word in words:
        if word == "--":
            break
        if word.startswith("-") and len(word) > 1 and not NUMBER.match(word):
            flag, _, value = word.partition("=")
            action = parser._option_string_actions.get(flag)
            if action is None:
                return [f"{' '.join(path)}: no option {flag}"]
            if flag in ("-h", "--help", "--version"):
                return []
            if not value and action.nargs not in (0, "?"):
                next(words, None)  # its value
            continue
        subs = subcommands(parser)
        if subs:
            if word not in subs:
                return [f"{' '.join(path)}: no subcommand {word!r} (it has: "
                        f"{', '.join(subs)})"]
            parser = subs[word]
            path.append(word)
            continue
        places = [a for a in parser._actions if not a.option_strings]
        choices = list(places[positionals].choices or ()) if positionals < len(places) else []
        if choices and not is_placeholder(word) and word not in choices:
            return [f"{' '.join(path)}: {word!r} is not one of "
                    f"{', '.join(map(str, choices))}"]
        positionals += 1
    if subcommands(parser):
        return [f"{' '.join(path)}: no subcommand given"]
    return []


def glued(args: list[str]) -> list[str]:
    """The words as ``swarm`` itself reads them (``--start -2,3,0`` is one value)."""
    from swarm.cli import glue_negative_values
    return glue_negative_values(list(args))


def script_problems(script: str, args: list[str], root: Path = ROOT) -> list[str]:
    """Whether a script of ours exists and takes every flag it is given."""
    path = root / script
    if not path.is_file():
        return [f"{script}: no such script"]
    flags = []
    for word in args:
        if word == "--":
            break
        if word.startswith("-") and len(word) > 1 and not NUMBER.match(word):
            flags.append(word.partition("=")[0])
    known = script_flags(path)
    return [f"{script}: no option {flag}" for flag in flags if flag not in known]


@functools.cache
def script_flags(path: Path) -> frozenset[str]:
    """The option strings a script's ``add_argument`` calls define (with ``-h`` and
    ``--help`` if it uses argparse at all)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    flags = {arg.value for node in ast.walk(tree)
             if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
             and node.func.attr == "add_argument"
             for arg in node.args
             if isinstance(arg, ast.Constant) and isinstance(arg.value, str)
             and arg.value.startswith("-")}
    uses_argparse = any(isinstance(n, ast.Attribute) and n.attr == "ArgumentParser"
                        for n in ast.walk(tree))
    return frozenset(flags | ({"-h", "--help"} if uses_argparse else set()))


def block_command_problems(block: Block, root: Path = ROOT) -> list[str]:
    if block.language not in SHELL:
        return []
    return [f"{block.where}: {problem}" for argv in commands(shell_script(block))
            for problem in command_problems(argv, root)]


# --- running a page's blocks --------------------------------------------------------

def block_env() -> dict[str, str]:
    """The environment of a block: this one's, with this virtualenv's ``swarm`` and
    ``python`` first on PATH, a fixed terminal width and none of the caller's
    ``ZENOH_RUNTIME``."""
    env = {k: v for k, v in os.environ.items() if k != "ZENOH_RUNTIME"}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["COLUMNS"] = "120"
    return env


def workdir(tmp: Path, root: Path = ROOT) -> Path:
    """A folder for a page's blocks: a copy of ``configs/`` in it."""
    shutil.copytree(root / "configs", tmp / "configs")
    return tmp


def run_block(block: Block, cwd: Path, timeout_s: float) -> subprocess.CompletedProcess[str]:
    """Run one block in ``cwd``; its exit status and output."""
    if block.language in SHELL:
        argv = ["bash", "-e", "-o", "pipefail", "-c", shell_script(block)]
    elif block.language == "python":
        script = cwd / f"block_{Path(block.page).stem}_{block.line}.py"
        script.write_text(block.text, encoding="utf-8")
        argv = [sys.executable, str(script)]
    else:
        raise ValueError(f"{block.where}: a {block.language} block is not run")
    return subprocess.run(argv, cwd=cwd, env=block_env(), capture_output=True, text=True,
                          timeout=timeout_s, stdin=subprocess.DEVNULL)


def failure(block: Block, done: subprocess.CompletedProcess[str]) -> str:
    """What to say of a block that failed."""
    tail = "\n".join((done.stdout + done.stderr).splitlines()[-20:])
    return f"{block.where}: exit {done.returncode}\n{block.text}---\n{tail}"
