"""sim.precompiled: the truth path's kernels compiled ahead of time give the JIT's bits, are used only
for arguments of exactly their compiled types, and spare a truth flight numba's import.

The reference is each kernel's own numba JIT dispatcher, compiled from the same source: a separate
compilation (another compiler driver, another target) of the same arithmetic, so equal bits show
that nothing (fused multiply-adds, a different libm, an argument taken in the wrong layout) changed
a number.
"""

from __future__ import annotations

import copy
import os
import subprocess
import sys

import numpy as np
import pytest

from sim import precompiled
from tests.conftest import REPO


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The ahead-of-time builds of this tree (the install's warm-up makes them; built here if missing)."""
    if not all(precompiled.precompiled_available(group) for group in precompiled.GROUPS):
        from sim.cli import main

        out = tmp_path_factory.mktemp("jit")
        main(["fly", "--no-plots", "--out", str(out / "closed")])
        main(["fly", "--mode", "truth", "--no-plots", "--out", str(out / "truth")])
        precompiled.build_all()
    for group in precompiled.GROUPS:
        assert precompiled.precompiled_available(group), group
    return precompiled


def same_bits(a, b) -> bool:
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(same_bits(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    return type(a) is type(b) and np.asarray(a).tobytes() == np.asarray(b).tobytes()


STEPS_JSBSIM = ("run_steps", "rail_steps", "settle_steps", "run_stretch")


def test_every_kernel_call_of_a_fly_gives_the_jit_dispatchers_bits(built, tmp_path, monkeypatch):
    """Every call a closed-loop and a truth `fly` make from Python (the sensors' noise filter, the
    event scan, the record's conversion, the quaternion, the official altimeter's barometer and lag,
    the descent, the CSV formatter) replayed on copies of its arguments: the ahead-of-time function
    and the JIT give the same result and leave the same bits in the arrays they write. (run_steps,
    rail_steps, settle_steps and run_stretch step JSBSim, which cannot be replayed: the whole flights' files below
    hold them.)"""
    calls = []
    original = precompiled.Kernel.__call__

    def recording(self, *args):
        calls.append((self, copy.deepcopy(args)))
        return original(self, *args)

    monkeypatch.setattr(precompiled.Kernel, "__call__", recording)
    import sim.results

    monkeypatch.setattr(sim.results, "can_fork_tasks", lambda: False)  # every call in this process
    from sim.cli import main

    assert main(["fly", "--no-plots", "--out", str(tmp_path / "closed")]) == 0
    assert main(["fly", "--mode", "truth", "--no-plots", "--out", str(tmp_path / "truth")]) == 0
    replayed = set()
    for kernel, args in calls:
        if kernel.name in STEPS_JSBSIM:
            continue
        matching = [function for function, checks in kernel.variants() if precompiled._accepts(checks, args)]
        assert matching, f"{kernel.module}.{kernel.name} was called with arguments of no compiled type"
        aot_args, jit_args = copy.deepcopy(args), copy.deepcopy(args)
        aot, jit = matching[0](*aot_args), kernel.jit()(*jit_args)
        assert same_bits(aot, jit), f"{kernel.module}.{kernel.name}"
        assert same_bits(aot_args, jit_args), f"{kernel.module}.{kernel.name} wrote other bits"
        replayed.add(f"{kernel.module}:{kernel.name}")
    expected = {f"{m}:{n}" for m, names in precompiled.PRECOMPILED.items() for n in names if n not in STEPS_JSBSIM}
    assert replayed == expected
    stepped = {kernel.name for kernel, _ in calls if kernel.name in STEPS_JSBSIM}
    assert stepped == set(STEPS_JSBSIM)  # each was called from Python (so each is compiled ahead of time)


@pytest.mark.parametrize("mode", ["truth", "closed"])
def test_a_fly_writes_the_same_files_with_and_without_the_ahead_of_time_code(built, tmp_path, mode):
    """The closed loop's files (three flights: closed loop, unbraked, oracle; its sensors, estimate
    and control) and the truth's, flown through the ahead-of-time stretch and kernels and through
    the JIT."""

    def fly(out, switch):
        env = dict(os.environ, TELLSIM_PRECOMPILED=switch)
        done = subprocess.run(
            [sys.executable, "-m", "sim.cli", "fly", "--mode", mode, "--no-plots", "--out", str(out)],
            cwd=REPO,
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert done.returncode == 0, done.stderr

    fly(tmp_path / "aot", "1")
    fly(tmp_path / "jit", "0")
    names = sorted(p.relative_to(tmp_path / "jit") for p in (tmp_path / "jit").rglob("*.csv"))
    assert names == sorted(p.relative_to(tmp_path / "aot") for p in (tmp_path / "aot").rglob("*.csv"))
    assert len(names) >= (3 if mode == "truth" else 10)
    for name in names:
        assert (tmp_path / "aot" / name).read_bytes() == (tmp_path / "jit" / name).read_bytes(), name
    import json

    summaries = [json.loads((tmp_path / run / "summary.json").read_text()) for run in ("aot", "jit")]
    for summary in summaries:
        summary.pop("wall_time_s", None)
    assert summaries[0] == summaries[1]


def test_arguments_of_another_type_go_to_the_jit_not_to_the_compiled_layout(built):
    """The ahead-of-time wrappers take whatever they are given as the compiled layout: a strided
    view is read as if contiguous and an int64 array as doubles (shown below on the raw function).
    The Kernel checks each argument first and gives those calls to the JIT, whose answer they get."""
    lag = precompiled.kernels_of("sim.sensors.kernels").first_order_lag
    (raw_function, _), *_ = lag.variants()
    x = np.linspace(0.0, 9.0, 10)
    assert same_bits(lag(x, 0.5), lag.jit()(x, 0.5))  # the compiled type: the compiled code
    strided = x[::2]
    assert not np.array_equal(raw_function(strided, 0.5), lag.jit()(strided, 0.5))  # the hazard
    assert same_bits(lag(strided, 0.5), lag.jit()(strided, 0.5))
    ints = np.arange(10)
    assert same_bits(lag(ints, 0.5), lag.jit()(ints, 0.5))
    read_only = x.copy()
    read_only.flags.writeable = False
    assert same_bits(lag(read_only, 0.5), lag.jit()(read_only, 0.5))
    assert same_bits(lag(x, 1), lag.jit()(x, 1))  # an int where the compiled code takes a float


def test_a_build_is_used_only_by_the_sources_it_was_built_from(built, monkeypatch):
    """The build's directory is named by a digest of the kernel modules and what they import: any
    other text of those files finds no build, and its calls are the JIT's."""
    import estimator.kernel_sources as kernel_sources

    before = precompiled.source_digest()
    real = kernel_sources.dependency_digest
    monkeypatch.setattr(
        kernel_sources,
        "dependency_digest",
        lambda path: real(path) + ("edited" if path.name == "descent_kernels.py" else ""),
    )
    assert precompiled.source_digest() != before
    assert not (precompiled.build_directory() / precompiled.MANIFEST_FILE).is_file()


@pytest.mark.parametrize("damage", ["library_not_a_module", "manifest_cut_short"])
def test_a_build_removed_or_damaged_while_loading_falls_back_to_the_jit(tmp_path, monkeypatch, damage):
    """Another process's build() replaces the group's build and removes its others, so a build found
    a moment ago may be gone, or half there, when it is read: that is not an error of the flight
    (it once surfaced as a fly's "No such file or directory"). The calls are the JIT's, with the
    same bits."""
    name = precompiled.MODULE_NAME.format(group="plain")
    (tmp_path / precompiled.MANIFEST_FILE).write_text('{"sim.descent_kernels:descent_kernel": []}')
    (tmp_path / f"{name}.cpython-311-x86_64-linux-gnu.so").write_bytes(b"not a shared object")
    if damage == "manifest_cut_short":
        (tmp_path / precompiled.MANIFEST_FILE).write_text('{"sim.descent_kernels:desc')
    monkeypatch.setattr(precompiled, "build_directory", lambda group="plain": tmp_path)
    monkeypatch.setitem(precompiled._loaded, "plain", None)  # this process's load, given back afterwards
    del precompiled._loaded["plain"]
    assert precompiled._load("plain") == {}
    assert not precompiled.precompiled_available("plain")


@pytest.mark.parametrize("mode", ["truth", "closed"])
def test_a_fly_imports_no_numba_when_its_kernels_are_precompiled(built, mode):
    """numba's import (0.25 s), llvmlite's and numba's registries: none of it when every kernel a fly
    calls from Python is precompiled (the modules Python holds name their kernels' modules lazily:
    estimator.lazy_module, sim.precompiled.kernels_of)."""
    code = (
        "import sys, tempfile\nfrom sim.cli import main\n"
        f"main(['fly', '--mode', '{mode}', '--no-plots', '--out', tempfile.mkdtemp() + '/run'])\n"
        "print('LOADED:' + ' '.join(m for m in sys.modules if m.split('.')[0] in ('numba', 'llvmlite')))\n"
        "print('SCIPY:' + ' '.join(m for m in sys.modules if m.startswith('scipy.linalg')))"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-2] == "LOADED:", done.stdout[-500:]
    # the discretisation's exponentials come from estimator.expm_cache (the warm-up, or the
    # fixture's flights, computed them), so scipy.linalg is not imported either
    assert done.stdout.splitlines()[-1] == "SCIPY:", done.stdout[-500:]


def test_the_install_goes_on_without_the_ahead_of_time_compiler(built, tmp_path, monkeypatch):
    """numba marks numba.pycc as pending deprecation: where it is gone (or a build fails), the
    warm-up's precompile step says why instead of failing the install, and calls stay the JIT's."""
    from sim import warm_up

    monkeypatch.setattr(precompiled, "build_directory", lambda group="plain": tmp_path / group)
    monkeypatch.setitem(sys.modules, "numba.pycc", None)  # importing it raises ImportError
    why = warm_up.precompile()
    assert why.startswith(("ImportError", "ModuleNotFoundError")) and "numba.pycc" in why, why
    assert not any(tmp_path.iterdir())  # nothing half-built is left
