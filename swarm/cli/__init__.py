"""The ``swarm`` command line: argument parsing only.

Every subcommand is a module of this package with the same two functions:
``add_parser(subparsers)`` defines its arguments, ``run(args, console)`` turns
them into typed options and calls the run, log or node layer. A
:class:`~swarm.config.ConfigError` from anywhere becomes one line on stderr and
exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import traceback
import types
from collections.abc import Sequence

from rich.console import Console

from swarm import __version__
from swarm.config import ConfigError

EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
#: What a path given on the command line can make an operation raise: bad input, one
#: line and exit 2 (any other OSError, a full disk say, keeps its traceback).
PATH_ERRORS = (FileNotFoundError, FileExistsError, NotADirectoryError, IsADirectoryError,
               PermissionError)
#: Subcommand -> the module of this package that defines it.
COMMANDS = {"up": "up", "sweep": "sweep", "join": "join", "view": "view", "log": "log",
            "node": "node", "secrets": "secrets", "scenario": "scenario",
            "router": "router", "law": "law", "replay": "replay"}
#: Flags whose value may start with "-" (a negative coordinate).
NEGATIVE_VALUE_FLAGS = ("--start",)


def _command(name: str) -> types.ModuleType:
    return importlib.import_module(f"swarm.cli.{COMMANDS[name]}")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every subcommand, or (``only``) of that one alone: a command's
    line needs no other's module, and importing all of them (the sweep's engine, the
    log tools…) cost ≈ 90 ms before ``swarm up`` could start (docs/benchmarks.md,
    "exp7's default run")."""
    parser = argparse.ArgumentParser(
        prog="swarm", description="Leader-follower robot formations on a Zenoh bus.")
    parser.add_argument("--version", action="version", version=f"swarm {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        if only is None or name == only:
            _command(name).add_parser(sub)
    return parser


def parser_for(argv: Sequence[str]) -> argparse.ArgumentParser:
    """The parser of ``argv``: of its subcommand alone when it begins with one (the
    top-level parser has no option that takes a value), else of every one (``swarm
    --help`` lists them all; a name that is none is refused among them all)."""
    return build_parser(argv[0] if argv and argv[0] in COMMANDS else None)


def glue_negative_values(argv: list[str]) -> list[str]:
    """``--start -2.5,3.5,0`` means ``--start=-2.5,3.5,0`` (argparse reads -2.5… as a flag)."""
    out: list[str] = []
    it = iter(argv)
    for arg in it:
        if arg in NEGATIVE_VALUE_FLAGS:
            value = next(it, None)
            out.append(arg if value is None else f"{arg}={value}")
        else:
            out.append(arg)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Parse, dispatch, and map errors to exit codes."""
    line = glue_negative_values(list(sys.argv[1:] if argv is None else argv))
    args = parser_for(line).parse_args(line)
    err = Console(stderr=True)
    try:
        # soft_wrap: a printed line stays one line (the terminal wraps it), so that a path
        # in it can be copied whole; tables still fit the terminal's width
        return int(_command(args.command).run(args, Console(soft_wrap=True)))
    except ConfigError as exc:
        err.print(f"swarm: error: {exc}", markup=False, highlight=False, soft_wrap=True)
        return EXIT_USAGE
    except PATH_ERRORS as exc:  # a path the command was given that cannot be used
        err.print(f"swarm: error: {os_error_line(exc)}", markup=False, highlight=False,
                  soft_wrap=True)
        return EXIT_USAGE
    except KeyboardInterrupt:
        err.print("swarm: interrupted", markup=False)
        return EXIT_INTERRUPTED


def os_error_line(exc: OSError) -> str:
    """``exc`` as one line: the file or files it names and the system's reason."""
    names = [str(n) for n in (exc.filename, exc.filename2) if n is not None]
    return f"{' -> '.join(names)}: {exc.strerror or exc}" if names else str(exc)


def entry() -> None:
    """The ``swarm`` command: :func:`main`, then exit without Python's finalisation.

    Every file a command writes is written (atomically) before it returns; what is
    left at interpreter exit are native threads of zenoh and the Foxglove server,
    which can keep a finished process alive (eclipse-zenoh/zenoh-python#434). A
    command that has said everything exits at once, with its code.

    SIGINT stops every command, however it was started: a job that a script puts in
    the background (``swarm up … &``) is started with SIGINT ignored, and Python then
    keeps it ignored, so ``kill -INT`` (or a supervisor's Ctrl-C) could not stop a
    launcher or a log server (seen: test runs launched that way hung on it).

    ``swarm up`` (distributed) starts the forkserver of its nodes first of all
    (:mod:`swarm.command`, the console script, before even this package is
    imported; here for ``python -m swarm.cli``): its imports then overlap this
    process's own. An error before the run leaves nothing behind: the forkserver
    ends with this process.
    """
    from swarm.process import dump_stacks_on_signal
    from swarm.runner.nodeserver import remove_node_server_files, start_node_server, wanted
    signal.signal(signal.SIGINT, signal.default_int_handler)
    dump_stacks_on_signal()  # kill -USR1: where this process is (swarm.process)
    from swarm.bus.session import zenoh_runtime_refusal
    try:
        refusal = zenoh_runtime_refusal()  # the user's; before use_node_runtime sets ours
    except KeyboardInterrupt:
        refusal, code = "interrupted", EXIT_INTERRUPTED
    else:
        code = EXIT_USAGE
    if refusal is not None:
        remove_node_server_files()  # swarm.command may have started the forkserver
        print(f"swarm: {'' if code == EXIT_INTERRUPTED else 'error: '}{refusal}",
              file=sys.stderr)
        os._exit(code)
    if sys.argv[1:2] in (["node"], ["join"]):  # this process is one node
        from swarm.bus.session import use_node_runtime
        use_node_runtime()
    try:
        if wanted(sys.argv[1:]):
            start_node_server()  # it imports the node code while this one builds its parser
        code = main()
    except SystemExit as exc:  # argparse's usage errors (2) and --help (0)
        code = exc.code if isinstance(exc.code, int) else \
            EXIT_OK if exc.code is None else EXIT_RUN_FAILED
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
    except KeyboardInterrupt:  # before a command's own handling took over
        code = EXIT_INTERRUPTED
    except BaseException:  # a defect: its traceback, then the same exit as any other
        traceback.print_exc()
        code = EXIT_RUN_FAILED
    finally:
        remove_node_server_files()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
