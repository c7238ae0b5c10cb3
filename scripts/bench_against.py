"""Benchmark: the closed loop's cost ratio of this tree against another revision, back to back.

This VM's speed drifts by up to 1.8x within minutes, so a speed change is only shown by runs that
alternate: REV's code and this tree's code each run scripts/bench_closed_loop.py in turn (in a
subprocess, with the same Python), `--rounds` times, and the medians of their ratios (closed loop
over JSBSim alone, itself a median of `--runs`) are printed. REV is checked out into a temporary
git worktree, removed afterwards.

    .venv/bin/python scripts/bench_against.py 3345a4c [--rounds 3] [--runs 5]
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from scripts.worktree import revision_tree  # noqa: E402

RATIO = re.compile(r"cost ratio closed loop / JSBSim\s+([0-9.]+)")


def cost_ratio(tree: Path, runs: int) -> float:
    """One run of tree's bench_closed_loop.py with tree's packages first on the path."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run(
        [sys.executable, str(tree / "scripts" / "bench_closed_loop.py"), "--runs", str(runs)],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
    )
    match = RATIO.search(done.stdout)
    if done.returncode != 0 or match is None:
        sys.exit(f"bench_closed_loop.py failed in {tree}:\n{done.stderr[-2000:]}")
    return float(match.group(1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("revision", help="git revision to compare against (e.g. a commit or main~3)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    if args.rounds < 1 or args.runs < 1:
        sys.exit("--rounds and --runs must be at least 1")
    with tempfile.TemporaryDirectory(prefix="tellsim-bench-") as tmp, revision_tree(args.revision, Path(tmp)) as other:
        theirs, ours = [], []
        for round_ in range(args.rounds):
            theirs.append(cost_ratio(other, args.runs))
            ours.append(cost_ratio(REPO, args.runs))
            print(f"round {round_ + 1}: {args.revision} {theirs[-1]:.1f}, this tree {ours[-1]:.1f}", flush=True)
    print(
        f"closed loop / JSBSim alone, median of {args.rounds} rounds: {args.revision} "
        f"{statistics.median(theirs):.1f}, this tree {statistics.median(ours):.1f} "
        f"(speed-up {statistics.median(theirs) / statistics.median(ours):.2f})"
    )


if __name__ == "__main__":
    main()
