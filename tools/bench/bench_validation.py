"""What validating every payload costs a distributed run: this tree against a baseline.

    python tools/bench/bench_validation.py [--baseline REF] [--runs 5] [--config CONFIG]

Checks out ``REF`` (default: the last commit before the nodes read the bus through
the typed decoders) into a temporary git worktree and runs, alternately, this
tree's and the baseline's ``swarm up CONFIG --no-record --rate max`` on the same
machine in the same session. Both launchers compute ``real_time_factor`` the same
way (simulated s / wall s, start-up included); the ratio of the medians is the
cost. Extra flags for this tree's runs (e.g. ``--secure``) go after ``--``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: The commit before typed decoders (main, "Ctrl-C stops every node at once again").
DEFAULT_BASELINE = "1a815f7"


def one_run(tree: Path, config: str, out: Path, extra: list[str]) -> dict:
    cmd = [sys.executable, "-m", "swarm.cli", "up", config, "--no-record", "--out", str(out),
           *extra]
    env = {**os.environ, "PYTHONPATH": str(tree), "COLUMNS": "120"}
    proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, timeout=300)
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
    return json.loads((out / "result.json").read_text())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--baseline", default=DEFAULT_BASELINE)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--config", default="configs/exp7.toml")
    ap.add_argument("extra", nargs="*", help="flags for this tree's runs only")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "baseline"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(base), args.baseline],
                       cwd=ROOT, check=True)
        try:
            rtf: dict[str, list[float]] = {"this": [], "baseline": []}
            for k in range(args.runs):
                for name, tree, extra in (("baseline", base, []), ("this", ROOT, args.extra)):
                    r = one_run(tree, args.config, Path(tmp) / f"{name}{k}", extra)
                    rtf[name].append(r["real_time_factor"])
            b, t = statistics.median(rtf["baseline"]), statistics.median(rtf["this"])
            print(f"{args.config} --no-record, {args.runs} runs each, alternating")
            print(f"  baseline {args.baseline}: RTF median {b:.2f} "
                  f"(min {min(rtf['baseline']):.2f}, max {max(rtf['baseline']):.2f})")
            print(f"  this tree {' '.join(args.extra)}: RTF median {t:.2f} "
                  f"(min {min(rtf['this']):.2f}, max {max(rtf['this']):.2f})")
            print(f"  cost: this / baseline wall per simulated s = {b / t:.3f}")
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=ROOT,
                           check=False)


if __name__ == "__main__":
    main()
