"""The docs' code blocks marked ``integration`` run as written (a real run each).

The convention is in :mod:`tests.unit.docblocks`: a page's blocks run in order in
one folder, so a block here may read what an earlier one of its page wrote; the
page's unmarked blocks run too, in their place.
"""

from __future__ import annotations

import pytest

from tests.unit.docblocks import (
    all_blocks,
    failure,
    run_block,
    runs_in_integration_tier,
    runs_in_unit_tier,
    workdir,
)

BLOCKS = all_blocks()
PAGES = sorted({b.page for b in BLOCKS if runs_in_integration_tier(b)})
TIMEOUT_S = 300.0


@pytest.mark.parametrize("page", PAGES)
def test_the_integration_blocks_of_a_page_run(page, tmp_path):
    cwd = workdir(tmp_path)
    for b in BLOCKS:
        if b.page == page and (runs_in_integration_tier(b) or runs_in_unit_tier(b)):
            done = run_block(b, cwd, TIMEOUT_S)
            assert done.returncode == 0, failure(b, done)
