"""`swarm log view`, headless: open, scrub, select a channel, play, quit; and snapshots."""

from __future__ import annotations

from pathlib import Path

import pytest

from swarm.logs.tui import LogViewer, fork_command
from tests.conftest import CONFIGS
from tests.integration.helpers import run_swarm


@pytest.fixture(scope="module")
def exp3_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("tui") / "exp3"
    r = run_swarm("up", str(CONFIGS / "exp3.toml"), "--in-process", "--out", str(out))
    assert r.returncode == 0, r.stderr
    return out / "run.mcap"


async def wait_for_curves(pilot) -> None:
    for _ in range(200):
        if pilot.app.curves:
            return
        await pilot.pause(0.05)
    raise AssertionError("error curves never loaded")


async def test_open_scrub_select_play_quit(exp3_log):
    app = LogViewer(exp3_log)
    async with app.run_test(size=(130, 42)) as pilot:
        await wait_for_curves(pilot)
        assert set(app.curves) == {"leader", "f1", "f2"}
        assert app.cursor_ns == app.start_ns
        for _ in range(10):
            await pilot.press("right")
        assert app.cursor_ns == app.start_ns + 5_000_000_000
        await pilot.press("shift+right")
        assert app.cursor_ns == app.start_ns + 10_000_000_000
        await pilot.press("end")
        assert app.cursor_ns == app.end_ns
        await pilot.press("home")
        table = app.query_one("#channels")
        for _ in range(3):
            await pilot.press("down")
        assert app.topic == str(table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value)
        inspector = str(app.query_one("#inspector").render())
        assert app.topic.split("/")[-1] in inspector
        await pilot.press("space")
        await pilot.pause(0.5)
        assert app.cursor_ns > app.start_ns  # playing moves the cursor
        await pilot.press("space")
        await pilot.press("question_mark")
        await pilot.press("q")
    assert app.return_code in (0, None)


def test_snapshot_at_ten_seconds(exp3_log, snap_compare):
    async def at_ten_seconds(pilot):
        await wait_for_curves(pilot)
        await pilot.press("shift+right", "shift+right", "down", "down")
        await pilot.pause(0.2)

    assert snap_compare(LogViewer(exp3_log), terminal_size=(130, 42), run_before=at_ten_seconds)


def test_snapshot_of_the_end(exp3_log, snap_compare):
    async def at_end(pilot):
        await wait_for_curves(pilot)
        await pilot.press("end")
        await pilot.pause(0.2)

    assert snap_compare(LogViewer(exp3_log), terminal_size=(130, 42), run_before=at_end)


async def test_f_shows_the_command_that_forks_the_run_at_the_cursor(exp3_log):
    app = LogViewer(exp3_log)
    async with app.run_test(size=(130, 42)) as pilot:
        await pilot.press("shift+right", "shift+right", "right", "f")
        assert app.fork_shown == f"swarm up --from {exp3_log} --at 10.5"
        await pilot.press("end", "f")
        last = app.log_file.last("clock")
        assert app.fork_shown.endswith(f" --at {last.msg['t']:g}")


def test_the_fork_command_is_quoted_and_at_a_ticks_time():
    assert fork_command(Path("runs/a b/run.mcap"), 0.1 + 0.2) == \
        "swarm up --from 'runs/a b/run.mcap' --at 0.3"
    assert fork_command(Path("run.mcap"), 12.0) == "swarm up --from run.mcap --at 12"
