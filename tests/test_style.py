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


def test_no_module_has_its_own_copy_of_a_shared_constant():
    """g0, the gas constants, dry air's molar mass and the Earth's radii are numbers in
    estimator/constants.py only (issue 19): any other module imports them. Docstrings and comments
    may quote them."""
    import io
    import tokenize

    shared = {9.80665, 8.31446261815324, 8.31432, 0.0289644, 287.05287, 6356766.0, 6371000.0, 6378137.0}
    shared |= {6.69437999014e-3}
    copies = []
    for package in ("sim", "estimator", "airbrake"):
        for path in sorted((REPO / package).rglob("*.py")):
            if path == REPO / "estimator" / "constants.py":
                continue
            for token in tokenize.generate_tokens(io.StringIO(path.read_text()).readline):
                if token.type != tokenize.NUMBER or token.string[-1] in "jJ":
                    continue
                value = float(int(token.string, 0)) if token.string[:2].lower() in ("0x", "0o", "0b") else None
                if (value if value is not None else float(token.string.replace("_", ""))) in shared:
                    copies.append(f"{path.relative_to(REPO)}:{token.start[0]} {token.string}")
    assert not copies, copies
