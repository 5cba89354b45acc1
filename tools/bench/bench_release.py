"""A run end to end against an earlier release of swarm: the same command, alternated.

    python tools/bench/bench_release.py --against fd1d86a [--pairs 150]
                                        [--config configs/exp7.toml] [--json out.json]

``swarm up CONFIG`` (the default run: distributed, the recorder on, ``--rate max``; the
console script's code, :data:`SWARM_COMMAND`) from
this checkout and from the files of git revision ``--against`` (``git archive``, into a
temporary folder; run by this interpreter with that folder first on ``PYTHONPATH``, so
both sides have the same Python and the same packages), in pairs: which side goes first
alternates, both trees' bytecode is compiled first, and one run of each is a warm-up
that is not counted. Each run is timed as the whole command (wall, start-up included),
its ticks (tick 0 to world's ``done``: ``ticks / lockstep_ticks_per_s`` of
``result.json``) and the launcher's CPU (user + system, ``os.wait4``: the command's own
process and the zenoh router in it; the nodes are the forkserver's children, not in it).

This machine's speed moves by tens of per cent within seconds, both sides alike, so a
side's median is a weak figure: what is printed is each pair's ratio (this checkout /
the release), their median, the middle half of them and a 95 % confidence interval of
that median (bootstrap over the pairs, 2,000 resamples, a fixed seed). A claim "no
slower" needs the interval's upper end at or below 1. The runs must all succeed, and
both sides' warm-ups must run the same number of ticks (the same work). A ``swarm``
command exits without waiting for its forkserver, which then ends on its own: a next
run may start while it does, on either side alike.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from rich.console import Console  # noqa: E402
from rich.progress import Progress  # noqa: E402
from rich.table import Table  # noqa: E402

#: The ``swarm`` console script, as pip writes it (``swarm.command:main``), run by ``-c`` so
#: that the side's tree (the working folder, first on ``sys.path``) is the one imported:
#: ``python -m swarm.cli`` starts the nodes' forkserver only after the command line's
#: imports, a user's ``swarm`` before them.
SWARM_COMMAND = "import sys; from swarm.command import main; sys.argv[0] = 'swarm'; main()"
#: Bootstrap resamples of the pairs, and their seed (the interval is the same each time
#: for the same pairs).
RESAMPLES, SEED = 2000, 20211


@dataclass(frozen=True)
class Run:
    """One command's figures (s), and the run's ticks."""

    whole_s: float
    ticks_s: float
    cpu_s: float
    sim_s: float
    ticks: int


@dataclass(frozen=True)
class Ratios:
    """The per-pair ratios of one measure: median, quartiles, the median's 95 % interval."""

    median: float
    q25: float
    q75: float
    low: float
    high: float
    lowest: float
    highest: float


def ratios(this: list[float], release: list[float]) -> Ratios:
    """The ratios ``this[i] / release[i]`` of the pairs, summed up (:class:`Ratios`); the
    interval: the 2.5 and 97.5 percentiles of the medians of RESAMPLES resamples of the
    pairs, drawn with replacement (seeded)."""
    r = np.asarray(this, dtype=float) / np.asarray(release, dtype=float)
    rng = np.random.default_rng(SEED)
    medians = np.median(r[rng.integers(0, len(r), size=(RESAMPLES, len(r)))], axis=1)
    q25, median, q75 = np.percentile(r, [25, 50, 75])
    low, high = np.percentile(medians, [2.5, 97.5])
    return Ratios(float(median), float(q25), float(q75), float(low), float(high),
                  float(r.min()), float(r.max()))


def release_tree(rev: str, into: Path) -> Path:
    """The files of git revision ``rev`` of this checkout, under ``into``."""
    try:
        data = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev],
                              check=True, capture_output=True).stdout
    except subprocess.CalledProcessError as exc:
        raise SystemExit(f"bench_release: --against {rev}: "
                         f"{exc.stderr.decode(errors='replace').strip()}") from None
    tree = into / f"release-{rev}"
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(tree, filter="data")
    return tree


def side_env(tree: Path | None) -> dict[str, str]:
    """The environment of a side's command: the release's tree first on the path."""
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(tree), *filter(None, [env.get("PYTHONPATH")])])
    return env


def check_side(tree: Path | None) -> None:
    """That a side imports swarm from its own tree (the release's shadows this install)."""
    where = subprocess.run([sys.executable, "-c", "import swarm; print(swarm.__file__)"],
                           cwd=tree or ROOT, env=side_env(tree), check=True,
                           capture_output=True,
                           text=True).stdout.strip()
    expected = (tree or ROOT) / "swarm" / "__init__.py"
    if Path(where).resolve() != expected.resolve():
        raise SystemExit(f"bench_release: that side imports swarm from {where}, "
                         f"not {expected}")


def run_once(tree: Path | None, config: Path, out: Path) -> Run:
    """``swarm up config`` of one side, timed (:class:`Run`)."""
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-c", SWARM_COMMAND, "up", str(config),
                             "--rate", "max", "--out", str(out)],
                            cwd=tree or ROOT, env=side_env(tree),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _pid, status, usage = os.wait4(proc.pid, 0)
    whole = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"bench_release: a run of {tree or ROOT} failed "
                         f"({proc.returncode}); see {out}")
    result = json.loads((out / "result.json").read_text())
    return Run(whole, result["ticks"] / result["lockstep_ticks_per_s"],
               usage.ru_utime + usage.ru_stime, float(result["sim_time_s"]),
               int(result["ticks"]))


def compile_tree(tree: Path) -> None:
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(tree / "swarm")], check=True)


def measure(release: Path, config_name: str, pairs: int, work: Path,
            console: Console) -> tuple[list[Run], list[Run]]:
    """``pairs`` alternated pairs of runs (after a warm-up of each): this side's, the
    release's."""
    sides: dict[str, tuple[Path | None, Path]] = {
        "this": (None, ROOT / config_name), "release": (release, release / config_name)}
    warm = {}
    for name, (tree, config) in sides.items():
        check_side(tree)
        compile_tree(tree or ROOT)
        warm[name] = run_once(tree, config, work / name)  # the warm-up
    if len({run.ticks for run in warm.values()}) != 1:
        raise SystemExit(f"bench_release: the two sides ran {warm['this'].ticks} and "
                         f"{warm['release'].ticks} ticks of {config_name}: not the same "
                         "work, no ratio")
    runs: dict[str, list[Run]] = {"this": [], "release": []}
    with Progress(console=console, transient=True) as progress:
        task = progress.add_task("pairs", total=pairs)
        for k in range(pairs):
            order = ["this", "release"] if k % 2 == 0 else ["release", "this"]
            for name in order:
                tree, config = sides[name]
                runs[name].append(run_once(tree, config, work / name))
            progress.advance(task)
    return runs["this"], runs["release"]


def table_of(this: list[Run], release: list[Run], rev: str) -> Table:
    table = Table(title=f"this checkout against {rev}: {len(this)} pairs",
                  caption="ratio: this / the release, the median of the pairs; 25-75 %: the "
                          "middle half of the pairs; 95 % CI: of the median (bootstrap)")
    for column in ("measure", rev, "this", "ratio", "25-75 %", "95 % CI", "range"):
        table.add_column(column, justify="left" if column == "measure" else "right")
    for label, field in (("whole command", "whole_s"), ("ticks", "ticks_s"),
                         ("launcher CPU", "cpu_s")):
        a = [getattr(r, field) for r in this]
        b = [getattr(r, field) for r in release]
        q = ratios(a, b)
        table.add_row(label, f"{np.median(b):.3f} s", f"{np.median(a):.3f} s",
                      f"{q.median:.3f}x", f"{q.q25:.3f}-{q.q75:.3f}",
                      f"{q.low:.3f}-{q.high:.3f}", f"{q.lowest:.2f}-{q.highest:.2f}")
    table.add_row("RTF, whole", f"{release[0].sim_s / np.median([r.whole_s for r in release]):.1f}",
                  f"{this[0].sim_s / np.median([r.whole_s for r in this]):.1f}", "", "", "", "")
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", required=True, help="the git revision to compare with")
    parser.add_argument("--pairs", type=int, default=150)
    parser.add_argument("--config", default="configs/exp7.toml",
                        help="the config, as a path in both trees")
    parser.add_argument("--json", type=Path, help="also write every run's figures here")
    args = parser.parse_args()
    if args.pairs < 2:
        parser.error("--pairs: at least 2")
    console = Console()
    with tempfile.TemporaryDirectory(prefix="bench-release-") as tmp:
        work = Path(tmp)
        release = release_tree(args.against, work)
        if not (release / args.config).is_file():
            raise SystemExit(f"bench_release: --config {args.config}: not in {args.against}")
        this, rel = measure(release, args.config, args.pairs, work, console)
    console.print(table_of(this, rel, args.against))
    if args.json is not None:
        args.json.write_text(json.dumps({"against": args.against, "config": args.config,
                                         "this": [asdict(r) for r in this],
                                         "release": [asdict(r) for r in rel]}, indent=1))


if __name__ == "__main__":
    main()
