"""tools/compare_laws.py's parts that need no run: what counts as success, and the
section spliced into a page that tools/results.py also writes."""

from __future__ import annotations

import importlib.util
import math
import sys

from tests.unit.docblocks import ROOT

spec = importlib.util.spec_from_file_location("compare_laws", ROOT / "tools" / "compare_laws.py")
assert spec is not None and spec.loader is not None
compare_laws = importlib.util.module_from_spec(spec)
sys.modules["compare_laws"] = compare_laws  # its dataclasses look their module up
spec.loader.exec_module(compare_laws)


def row(**kw):
    base = {"time_to_formation_s": 45.0, "collisions": 0, "parked": 0, "completed": False,
            "first_collision": "", "follower_iae_m_s": 10.0, "min_separation_m": 0.8,
            "max_distance_error_m": 0.01}
    return {**base, **kw}


def test_success_is_formed_without_a_collision_whatever_the_stop_rule():
    assert compare_laws.ok(row())  # noise: formed, the stop rule never met
    assert not compare_laws.ok(row(time_to_formation_s=math.nan))
    assert not compare_laws.ok(row(collisions=1, first_collision="f1–obstacle at 3.0 s"))
    assert not compare_laws.ok(row(parked=1))
    cell = compare_laws.cell_of([row(), row(collisions=2, first_collision="f1–f2 at 9.0 s")])
    assert (cell.runs, cell.ok, cell.collisions, cell.first_collision) == \
        (2, 1, 2, "f1–f2 at 9.0 s")
    assert compare_laws.overview_cell(cell) == "**✗** 1/2 collision f1–f2 at 9.0 s"
    assert compare_laws.overview_cell(compare_laws.cell_of([row()])) == "✓ 45.0 s"


def test_the_section_replaces_its_old_self_or_joins_the_end_and_nothing_else_moves():
    block = f"{compare_laws.BEGIN}\nnew\n{compare_laws.END}"
    page = "# Results\n\ntables\n"
    once = compare_laws.splice(page, block)
    assert once == f"# Results\n\ntables\n\n{block}\n"
    old = once.replace("new", "old")
    assert compare_laws.block_of(old) == block.replace("new", "old")
    assert compare_laws.splice(old, block) == once
    assert compare_laws.block_of(page) is None


def test_tools_results_keeps_the_section_when_it_rewrites_the_page():
    source = (ROOT / "tools" / "results.py").read_text(encoding="utf-8")
    assert "from compare_laws import block_of, splice" in source
    assert "splice(text, kept)" in source
