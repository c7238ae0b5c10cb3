"""A git revision of this repository checked out beside it, for before/after benchmarks."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


@contextmanager
def revision_tree(revision: str, parent: Path) -> Iterator[Path]:
    """REVISION checked out into a detached git worktree under `parent`, removed afterwards; an
    unknown revision ends the script with a one-line message."""
    resolved = subprocess.run(
        ["git", "rev-parse", "--verify", "--quiet", revision + "^{commit}"], cwd=REPO, capture_output=True, text=True
    )
    if resolved.returncode != 0:
        sys.exit(f"no such git revision: {revision}")
    tree = parent / "tree"
    subprocess.run(
        ["git", "worktree", "add", "--detach", "--quiet", str(tree), resolved.stdout.strip()], cwd=REPO, check=True
    )
    try:
        yield tree
    finally:
        subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=REPO, check=False)
