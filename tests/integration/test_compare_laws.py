"""tools/compare_laws.py on a slice (one experiment, one condition), so that the
command that makes docs/results.md's comparison cannot rot."""

from __future__ import annotations

import subprocess
import sys

from tests.tiers import liveness_s
from tests.unit.docblocks import ROOT

SCRIPT = ROOT / "tools" / "compare_laws.py"
BEGIN = "<!-- compare_laws: begin"
END = "<!-- compare_laws: end -->"


def run_script(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True,
                          text=True, timeout=liveness_s(240), cwd=ROOT)


def test_a_slice_writes_its_section_between_the_markers_and_keeps_the_page(tmp_path):
    doc, fig = tmp_path / "results.md", tmp_path / "laws.png"
    doc.write_text("# Results\n\nwhat tools/results.py wrote\n", encoding="utf-8")
    args = ("--experiments", "exp1", "--conditions", "clean", "--jobs", "1",
            "--doc", str(doc), "--figure", str(fig))
    for _ in range(2):  # the second run replaces the section, it does not add one
        done = run_script(*args)
        assert done.returncode == 0, done.stdout + done.stderr
    text = doc.read_text(encoding="utf-8")
    assert text.startswith("# Results\n\nwhat tools/results.py wrote\n\n" + BEGIN)
    assert text.count(BEGIN) == 1 and text.rstrip().endswith(END)
    assert "| law | condition | exp1 |" in text
    for law in ("apf", "apf as printed", "l–φ", "consensus"):
        assert f"| {law} | clean | ✓ " in text, law  # every law forms exp1, clean
    assert ("`python tools/compare_laws.py --seeds 1 --jobs 1 --experiments exp1 "
            "--conditions clean`") in text
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_condition_it_does_not_know_is_one_line():
    done = run_script("--conditions", "clean,fog", "--doc", "/nonexistent/x.md")
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].endswith(
        "--conditions: one of clean, latency, dropout, noise")
