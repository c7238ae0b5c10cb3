"""The tree is formatted and linted as pyproject.toml's [tool.ruff] says (ruff, in the test extras)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.conftest import REPO


@pytest.mark.parametrize("command", [["check", "."], ["format", "--check", "."]], ids=["check", "format"])
def test_ruff_passes_on_the_whole_tree(command):
    result = subprocess.run([sys.executable, "-m", "ruff", *command], cwd=REPO, capture_output=True, text=True)
    assert result.returncode == 0, (result.stdout + result.stderr)[-3000:]


def test_no_kernel_takes_more_than_ten_arguments():
    """Compiled kernels take their state as named tuples (issue 19), not long positional lists
    that a caller can misorder silently: at most 10 parameters for every numba-compiled function."""
    import ast

    too_many = []
    for package in ("sim", "estimator", "airbrake"):
        for path in sorted((REPO / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.FunctionDef) and any("jit" in ast.unparse(d) for d in node.decorator_list):
                    if len(node.args.args) > 10:
                        too_many.append(f"{path.relative_to(REPO)}:{node.name} ({len(node.args.args)})")
    assert not too_many, too_many
