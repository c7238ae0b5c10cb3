"""Which install of a package this is, found without importing it: its folder and the hash of its
version file. A build or a cache of results made with a package names it by this, so another
install (another version) never reuses them (sim.precompiled, estimator.expm_cache)."""

from __future__ import annotations

import hashlib
import importlib.util
from pathlib import Path


def package_stamp(name: str) -> str:
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None:
        return f"{name}: absent"
    folder = Path(spec.origin).parent
    version = next((folder / f for f in ("_version.py", "version.py") if (folder / f).is_file()), None)
    content = version.read_bytes() if version is not None else b""
    return f"{name}: {folder} {hashlib.sha256(content).hexdigest()}"
