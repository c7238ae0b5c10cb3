"""The compiled kernels' cache (estimator.numba_cache, numba_locator, kernel_sources): numba itself
checks only the file defining a function and would reuse a caller compiled with an old callee;
tellsim's locator stamps each kernel with the files it is compiled from, so an edit compiles
again what depends on it, and only that."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

from estimator import kernel_sources, numba_cache
from tests.conftest import REPO

PROBE = textwrap.dedent(
    """
    import json
    from pkg.a import f
    from pkg.c import h
    values = [f(), h()]
    print(json.dumps({"values": values, "f_hits": sum(f.stats.cache_hits.values()),
                      "h_hits": sum(h.stats.cache_hits.values())}))
    """
)


def _run(tmp_path) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "TELLSIM_NUMBA"))}
    env.update(
        NUMBA_CACHE_DIR=str(tmp_path / "cache"),
        NUMBA_CACHE_LOCATOR_CLASSES=numba_cache.LOCATOR,
        PYTHONPATH=os.pathsep.join([str(tmp_path), str(REPO)]),
    )
    out = subprocess.run(
        [sys.executable, "-c", PROBE], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_kernel_is_compiled_again_when_a_file_it_imports_changes_and_only_then(tmp_path):
    """f (pkg/a.py) calls g (pkg/b.py); h (pkg/c.py) stands alone. Changing g's result must
    reach f, which numba's own locator does not do (f kept returning the old value); a comment in
    c.py compiles h again and leaves f cached."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    kernel = "from numba import njit\n{imports}\n\n@njit(cache=True)\ndef {name}():\n    return {body}\n"
    (pkg / "b.py").write_text(kernel.format(imports="", name="g", body="1"))
    (pkg / "a.py").write_text(kernel.format(imports="from pkg.b import g", name="f", body="g() + 10"))
    (pkg / "c.py").write_text(kernel.format(imports="", name="h", body="3"))
    first = _run(tmp_path)
    assert first["values"] == [11, 3] and first["f_hits"] == first["h_hits"] == 0
    again = _run(tmp_path)
    assert again["values"] == [11, 3] and again["f_hits"] == again["h_hits"] == 1
    (pkg / "b.py").write_text(kernel.format(imports="", name="g", body="2"))
    edited = _run(tmp_path)
    assert edited["values"] == [12, 3] and edited["f_hits"] == 0 and edited["h_hits"] == 1
    (pkg / "c.py").write_text("# a comment\n" + kernel.format(imports="", name="h", body="3"))
    commented = _run(tmp_path)
    assert commented["values"] == [12, 3] and commented["f_hits"] == 1 and commented["h_hits"] == 0


def test_the_project_kernels_stamps_follow_their_imports_and_the_c_headers():
    deps = {p.relative_to(REPO).as_posix() for p in kernel_sources.dependencies(REPO / "sim" / "stretch_kernels.py")}
    for name in (
        "sim/sensor_feed_kernels.py",
        "sim/sensors/bank_kernels.py",
        "sim/sensors/fault_plan_kernels.py",
        "sim/truth.py",
        "estimator/c_calls.py",
        "airbrake/c_calls.py",
        "estimator/c/ts_estimator.h",
        "airbrake/c/ts_predict.h",
        "sim/__init__.py",
    ):
        assert name in deps
    # an import inside a function (sim.recovery's of the descent) is not followed; the descent's
    # kernel module imports it at module level
    descent_users = [
        p.relative_to(REPO).as_posix()
        for p in numba_cache.kernel_files()
        if REPO / "sim" / "descent.py" in kernel_sources.dependencies(p)
    ]
    assert descent_users == ["sim/descent_kernels.py"]


def test_relative_and_parenthesised_imports_are_followed(tmp_path):
    pkg = tmp_path / "top" / "sub"
    pkg.mkdir(parents=True)
    for d in (tmp_path / "top", pkg):
        (d / "__init__.py").write_text("")
    (pkg / "one.py").write_text("X = 1\n")
    (pkg / "two.py").write_text("Y = 2\n")
    (tmp_path / "top" / "three.py").write_text("Z = 3\n")
    (tmp_path / "top" / "four.py").write_text("W = 4\n")
    (pkg / "main.py").write_text(
        "from .one import X\nfrom top.sub import (\n    two,\n)\nfrom .. import three  # comment\n"
        "def later():\n    from top import four\n"
    )
    names = {p.relative_to(tmp_path).as_posix() for p in kernel_sources.dependencies(pkg / "main.py")}
    assert names == {
        "top/__init__.py",
        "top/sub/__init__.py",
        "top/sub/main.py",
        "top/sub/one.py",
        "top/sub/two.py",
        "top/three.py",
    }


def test_numba_uses_the_precisions_directory_and_the_locator():
    import numba.core.config

    directory = numba_cache.configure()
    assert numba.core.config.CACHE_DIR == directory
    assert numba.core.config.CACHE_LOCATOR_CLASSES == numba_cache.LOCATOR
    assert directory == str(numba_cache.CACHE_ROOT / "double")


def test_each_precision_keeps_its_own_kernels_and_only_those(tmp_path, monkeypatch):
    """Configuring the double build removes older layouts and strays, not the float build's
    kernels (they are compiled for float32 arrays; flying float again would recompile)."""
    import numba.core.config

    for name in ("double-0ld", "float", "single-bad", "0123456789abcdef"):
        (tmp_path / name).mkdir()
    monkeypatch.setattr(numba_cache, "CACHE_ROOT", tmp_path)
    monkeypatch.setattr(numba_cache, "_configured", None)
    monkeypatch.setattr(numba.core.config, "CACHE_DIR", numba.core.config.CACHE_DIR)
    monkeypatch.delenv("TELLSIM_FLIGHT_REAL", raising=False)
    monkeypatch.setenv("NUMBA_CACHE_DIR", "")
    monkeypatch.setenv("TELLSIM_NUMBA_CACHE_SET", "1")
    directory = numba_cache.configure()
    assert directory == str(tmp_path / "double")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["float"]
