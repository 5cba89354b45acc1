"""bench_release's summary of the pairs (tools/bench/bench_release.py): the per-pair
ratios' median, quartiles and a bootstrap interval of the median, the same each time."""

from __future__ import annotations

import subprocess

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tools.bench.bench_release import ROOT, Ratios, ratios, release_tree

times = st.floats(0.5, 5.0)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(times, times), min_size=2, max_size=60))
def test_the_interval_holds_the_median_and_the_range_holds_the_interval(pairs):
    this, release = [a for a, _ in pairs], [b for _, b in pairs]
    q = ratios(this, release)
    assert q.lowest <= q.low <= q.median <= q.high <= q.highest
    assert q.lowest <= q.q25 <= q.median <= q.q75 <= q.highest
    assert ratios(this, release) == q  # seeded: the same pairs, the same interval


def test_pairs_that_differ_by_a_factor_give_that_factor_exactly():
    release = [1.0, 2.0, 1.5, 3.0, 0.7]
    assert ratios([2 * r for r in release], release) == Ratios(2.0, 2.0, 2.0, 2.0, 2.0,
                                                               2.0, 2.0)


def test_a_slower_side_in_every_pair_is_not_called_no_slower():
    """Every pair 3-7 % slower: the interval's upper end is above 1 (and its lower too)."""
    release = [1.0 + 0.1 * (k % 5) for k in range(30)]
    this = [r * (1.03 + 0.01 * (k % 5)) for k, r in enumerate(release)]
    q = ratios(this, release)
    assert 1.0 < q.low <= q.median <= q.high <= 1.07


@pytest.mark.integration  # it runs git
@pytest.mark.skipif(not (ROOT / ".git").exists(), reason="not a git checkout")
def test_the_release_tree_is_that_revisions_files(tmp_path):
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], check=True,
                          capture_output=True, text=True).stdout.strip()
    tree = release_tree(head, tmp_path)
    shown = subprocess.run(["git", "-C", str(ROOT), "show", f"{head}:configs/exp7.toml"],
                           check=True, capture_output=True).stdout
    assert (tree / "configs" / "exp7.toml").read_bytes() == shown
    with pytest.raises(SystemExit, match="--against no-such-rev"):
        release_tree("no-such-rev", tmp_path)
