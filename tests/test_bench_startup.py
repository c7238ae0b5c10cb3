"""scripts/bench_startup.py's warm-up gives each tree what its install leaves: a revision checked out
beside this one runs its own `python -m sim.warm_up` (the ahead-of-time kernels among what it
builds) before it is timed, not only its commands once. Without it, a revision with ahead-of-time
kernels was timed on numba's JIT (1.32 s for d265e93's truth `fly`, which takes 0.5 s installed)."""

from __future__ import annotations

from pathlib import Path

from scripts import bench_startup

_CLI = """
import sys
from pathlib import Path
with open(Path(__file__).resolve().parent.parent / "calls.log", "a") as log:
    log.write(" ".join(sys.argv[1:]) + "\\n")
"""


def _tree(root: Path, with_warm_up: bool) -> Path:
    """A stand-in tree: a sim package whose cli logs its arguments, and maybe a warm_up that logs."""
    (root / "sim").mkdir(parents=True)
    (root / "sim" / "__init__.py").write_text("")
    (root / "sim" / "cli.py").write_text(_CLI)
    if with_warm_up:
        (root / "sim" / "warm_up.py").write_text(_CLI.replace("sys.argv[1:]", '["warm_up"]'))
    return root


def _calls(tree: Path) -> list[str]:
    return (tree / "calls.log").read_text().splitlines()


def test_a_tree_with_an_install_warm_up_runs_it_before_its_commands(tmp_path):
    tree = _tree(tmp_path / "tree", with_warm_up=True)
    bench_startup.warm_up(tree, tmp_path / "out")
    calls = _calls(tree)
    assert calls[0] == "warm_up"
    assert len(calls) == 1 + len(bench_startup.COMMANDS)
    assert calls[1] == "--help"


def test_an_older_tree_without_one_is_warmed_by_its_commands_alone(tmp_path):
    tree = _tree(tmp_path / "old", with_warm_up=False)
    bench_startup.warm_up(tree, tmp_path / "out")
    assert "warm_up" not in _calls(tree)
    assert len(_calls(tree)) == len(bench_startup.COMMANDS)
