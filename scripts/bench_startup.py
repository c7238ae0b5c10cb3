"""Benchmark: how long tellsim's commands take from a fresh process, this tree against another revision.

Each command runs as a whole process (`python -m sim.cli ...`, the same Python, the tree's packages
first on the path), after each tree's warm-up (`warm_up`: its install's `python -m sim.warm_up`,
which builds its C flight code and its ahead-of-time kernels into its own caches, then one run of
each command, so the counted runs are warm). Runs alternate between the trees,
REV then this tree, `--runs` times, and the medians of the wall times are printed with the ratio.
Without REV only this tree is timed. REV is checked out into a temporary git worktree, removed
afterwards.

    .venv/bin/python scripts/bench_startup.py [REV] [--runs 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from contextlib import ExitStack
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from scripts.worktree import revision_tree  # noqa: E402

COMMANDS = {
    "--help": ["--help"],
    "fly --mode truth --no-plots": ["fly", "--mode", "truth", "--no-plots"],
    "fly --no-plots": ["fly", "--no-plots"],
    "fly": ["fly"],
}


def tree_env(tree: Path) -> dict[str, str]:
    """The environment a tree's processes run in: its packages first, its own kernel cache."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    env.pop("NUMBA_CACHE_DIR", None)  # each tree's own kernel cache
    env.pop("TELLSIM_NUMBA_CACHE_SET", None)
    return env


def warm_up(tree: Path, out: Path) -> None:
    """Bring a tree's caches to what its install leaves, then run each command once: its own
    `python -m sim.warm_up` where it has one (the C flight code and, since d265e93's round, the
    kernels compiled ahead of time, without which that tree's `fly` runs its kernels through
    numba's JIT: the comparison was unfair to it), else the commands' first runs compile."""
    if (tree / "sim" / "warm_up.py").is_file():
        done = subprocess.run(
            [sys.executable, "-m", "sim.warm_up"], cwd=tree, env=tree_env(tree), capture_output=True, text=True
        )
        if done.returncode != 0:
            sys.exit(f"`python -m sim.warm_up` failed in {tree}:\n{done.stderr[-2000:]}")
    for command in COMMANDS.values():
        wall_s(tree, command, out)


def wall_s(tree: Path, args: list[str], out: Path) -> float:
    extra = ["--out", str(out)] if args[0] == "fly" else []
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "sim.cli", *args, *extra], cwd=tree, env=tree_env(tree), capture_output=True, text=True
    )
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"`tellsim {' '.join(args)}` failed in {tree}:\n{done.stderr[-2000:]}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("revision", nargs="?", default=None, help="git revision to compare against")
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    if args.runs < 1:
        sys.exit("--runs must be at least 1")
    with tempfile.TemporaryDirectory(prefix="tellsim-startup-") as tmp, ExitStack() as stack:
        trees = {"this tree": REPO}
        if args.revision is not None:
            trees = {args.revision: stack.enter_context(revision_tree(args.revision, Path(tmp))), "this tree": REPO}
        times = {(name, label): [] for name in trees for label in COMMANDS}
        for tree in trees.values():
            warm_up(tree, Path(tmp) / "out")
        for _ in range(args.runs):
            for label, command in COMMANDS.items():
                for name, tree in trees.items():
                    times[name, label].append(wall_s(tree, command, Path(tmp) / "out"))
    names = list(trees)
    print(f"wall time of a fresh process, median of {args.runs} (warm caches)")
    print("| command | " + " | ".join(names) + (" | ratio |" if len(names) == 2 else " |"))
    print("|---" * (len(names) + 1 + (len(names) == 2)) + "|")
    for label in COMMANDS:
        medians = [statistics.median(times[name, label]) for name in names]
        ratio = f" | {medians[1] / medians[0]:.2f}" if len(names) == 2 else ""
        print(f"| `tellsim {label}` | " + " | ".join(f"{m:.2f} s" for m in medians) + ratio + " |")


if __name__ == "__main__":
    main()
