"""Atomic writes: the whole text or nothing, with the permissions the user's umask gives."""

from __future__ import annotations

import os
import stat

import pytest

from swarm.files import write_json_atomic, write_text_atomic


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_a_written_file_has_the_mode_the_umask_gives(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        write_text_atomic(tmp_path / "sub" / "result.txt", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "sub" / "result.txt").stat().st_mode) == mode


def test_a_write_replaces_the_file_whole_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "result.json"
    write_json_atomic(path, {"a": 1})
    write_json_atomic(path, {"b": 2})
    assert path.read_text() == '{\n  "b": 2\n}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["result.json"]


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "result.json"
    write_json_atomic(path, {"a": 1})
    with pytest.raises(TypeError):
        write_json_atomic(path, {"a": object()})
    with pytest.raises(UnicodeEncodeError):
        write_text_atomic(path, "\udcff")
    assert path.read_text() == '{\n  "a": 1\n}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["result.json"]


def test_a_run_folder_and_what_it_holds_are_private_whatever_the_umask(tmp_path):
    """Run folders had been 0755 and their files 0644 under the usual umask (022),
    though docs/security.md said they were the user's."""
    from swarm.files import make_run_folder, private_run_files
    old = os.umask(0o022)
    try:
        (tmp_path / "runs").mkdir()
        (tmp_path / "runs" / "old").mkdir()  # an earlier run's (--force): 0755
        make_run_folder(tmp_path / "runs" / "old")
        make_run_folder(tmp_path / "runs" / "new" / "deeper")
        assert os.umask(0o022) == 0o022  # making them leaves the umask as it was
        mine = private_run_files()
        try:
            write_text_atomic(tmp_path / "runs" / "new" / "result.json", "{}")
            with open(tmp_path / "runs" / "new" / "run.mcap", "wb"):
                pass
        finally:
            os.umask(mine)
    finally:
        os.umask(old)
    mode = lambda p: stat.S_IMODE(p.stat().st_mode)  # noqa: E731
    runs = tmp_path / "runs"
    assert mode(runs / "old") == mode(runs / "new") == mode(runs / "new" / "deeper") == 0o700
    assert mode(runs / "new" / "result.json") == mode(runs / "new" / "run.mcap") == 0o600
    assert mode(runs) == 0o755  # a folder of the user's, not the run's, is left as it is
