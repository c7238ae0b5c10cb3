"""The kernels Python calls, compiled ahead of time, so that a warm `fly` need not load numba.

A warm `tellsim fly` spent about half a second on numba: its import (0.2-0.3 s), the registries its
first cached kernel loads (0.3 s) and the cached code itself, for the few kernels Python calls (the
truth path's JSBSim stepping, event scan, record conversion, official altimeter and descent, the
CSV formatter, the sensors' noise filter, and the closed loop's stretch). numba's ahead-of-time
compiler (`numba.pycc`) compiles those very functions, from the same source, into two extension
modules at install time (`build_all`, called by sim.warm_up): "plain", and "flight_code", whose
stretch calls the C flight code by symbol (estimator.c_library loads it with its symbols global
first). Importing one takes under a millisecond and needs no numba.

`kernels_of(module)` stands for a kernel module (`kernels_of("sim.truth_kernels").scan_events`).
A call goes to the ahead-of-time code when its arguments are exactly the types it was compiled
for, and otherwise to the module's JIT dispatcher (which imports numba), so nothing changes but
the cost:
- the compiled signatures are the ones the install's warm-up flights used from Python (recorded
  in MANIFEST_FILE beside the module); the ahead-of-time wrappers convert whatever they are given
  without checking (a strided view, an int64 array or a read-only array would be taken as the
  compiled layout: a silent wrong answer), so `_accepts` checks every argument against the
  signature first: the array's type, dtype, dimensions, contiguity, writability and alignment,
  and each scalar's exact type;
- a build is used only when it was made from the sources of this tree (its directory is named by
  a digest of its kernel modules and of every file they import, estimator.kernel_sources, of the
  numba, numpy, llvmlite and Python it was built with and, for the stretch, of the flight code's
  precision); otherwise, or with TELLSIM_PRECOMPILED=0, every call is the JIT's;
- the compiled code is the same arithmetic in the same order as the JIT's (neither contracts to
  fused multiply-adds; both call the same libm), and tests/test_precompiled.py holds each kernel to
  its JIT dispatcher bit for bit, and whole flights' files to those flown with the JIT.

Compiled code (numba) that calls these kernels imports the kernel modules themselves.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from estimator.lazy_module import LazyModule
from estimator.package_stamp import package_stamp

# the kernel modules whose functions are compiled ahead of time, and the functions, in two builds:
# "plain" (the truth path's, and the sensors' noise filter) and "flight_code", whose kernels call
# the C flight code by symbol (the library of the chosen precision is loaded before the module)
GROUPS = {
    "plain": {
        "sim.jsbsim_native_kernels": ("run_steps",),
        "sim.rail_kernels": ("rail_steps", "settle_steps"),
        "sim.truth_kernels": ("sensor_columns_into", "scan_events", "euler_zyx_to_quaternion"),
        "sim.sensors.kernels": ("barometer", "first_order_lag"),
        "sim.descent_kernels": ("descent_kernel",),
        "sim.csv_kernels": ("csv_lines_fast",),
        "sim.sensors.ar_filter": ("all_pole_filter",),
    },
    "flight_code": {
        "sim.stretch_kernels": ("run_stretch",),
    },
}
PRECOMPILED = {module: names for group in GROUPS.values() for module, names in group.items()}
GROUP_OF = {module: group for group, modules in GROUPS.items() for module in modules}
MODULE_NAME = "tellsim_precompiled_{group}"
MANIFEST_FILE = "signatures.json"
ENV_SWITCH = "TELLSIM_PRECOMPILED"
ROOT = Path(__file__).resolve().parent.parent


def source_digest(group: str = "plain") -> str:
    """The digest that names a group's build: its kernel modules and what they import (their text),
    the numba, numpy and llvmlite installs, the Python (its version and ABI) and, for the flight
    code's group, the precision of the C library its kernels call."""
    from estimator.kernel_sources import dependency_digest

    digest = hashlib.sha256(group.encode())
    modules = GROUPS[group]
    for module in sorted(modules):
        path = ROOT.joinpath(*module.split(".")).with_suffix(".py")
        digest.update(f"{module} {dependency_digest(path)} {modules[module]}\n".encode())
    for package in ("numba", "numpy", "llvmlite"):
        digest.update(package_stamp(package).encode() + b"\n")
    digest.update(f"{sys.version} {sys.implementation.cache_tag} {sys.platform}".encode())
    if group == "flight_code":
        from estimator import precision

        digest.update(f"flight code in {precision.requested()}".encode())
    return f"{group}-{digest.hexdigest()[:20]}"


def build_directory(group: str = "plain") -> Path:
    from estimator.numba_cache import CACHE_ROOT, PRECOMPILED_DIRECTORY

    return CACHE_ROOT / PRECOMPILED_DIRECTORY / source_digest(group)


# --- argument specifications: what a compiled signature accepts, without numba at run time ---


def _spec_of(numba_type) -> dict:
    """The JSON description of one argument type of a compiled signature (at build time)."""
    from numba.core import types
    from numba.np.numpy_support import as_dtype

    if isinstance(numba_type, types.Literal):  # a compiled caller's constant, compiled into the code
        raise TypeError(f"no ahead-of-time argument for the constant {numba_type}")
    if isinstance(numba_type, types.Array):
        dtype = as_dtype(numba_type.dtype)
        return {
            "kind": "array",
            "dtype": dtype.descr if dtype.names else dtype.str,
            "ndim": numba_type.ndim,
            "layout": numba_type.layout,
            "mutable": bool(numba_type.mutable),
            "aligned": bool(numba_type.aligned),
        }
    if isinstance(numba_type, types.Boolean):
        return {"kind": "bool"}
    if isinstance(numba_type, types.Integer):
        if numba_type.bitwidth != 64 or not numba_type.signed:
            raise TypeError(f"no ahead-of-time argument for {numba_type}")
        return {"kind": "int"}
    if isinstance(numba_type, types.Float):
        if numba_type.bitwidth != 64:
            raise TypeError(f"no ahead-of-time argument for {numba_type}")
        return {"kind": "float"}
    if isinstance(numba_type, types.BaseNamedTuple):
        cls = numba_type.instance_class
        return {
            "kind": "namedtuple",
            "class": f"{cls.__module__}:{cls.__qualname__}",
            "items": [_spec_of(t) for t in numba_type.types],
        }
    if isinstance(numba_type, types.BaseTuple):
        return {"kind": "tuple", "items": [_spec_of(t) for t in numba_type.types]}
    raise TypeError(f"no ahead-of-time argument for {numba_type}")


def _checker(spec: dict):
    """A predicate: does a Python value have exactly the type `spec` describes?"""
    kind = spec["kind"]
    if kind == "array":
        raw = spec["dtype"]
        dtype = np.dtype([tuple(field) for field in raw] if isinstance(raw, list) else raw)
        ndim, layout, mutable, aligned = spec["ndim"], spec["layout"], spec["mutable"], spec["aligned"]

        def check(value) -> bool:
            if type(value) is not np.ndarray or value.ndim != ndim or value.dtype != dtype:
                return False
            flags = value.flags
            if layout == "C" and not flags.c_contiguous or layout == "F" and not flags.f_contiguous:
                return False
            return (flags.writeable or not mutable) and (flags.aligned or not aligned)

        return check
    if kind == "float":
        return lambda value: type(value) is float or type(value) is np.float64
    if kind == "int":
        return lambda value: (type(value) is int and -(2**63) <= value < 2**63) or type(value) is np.int64
    if kind == "bool":
        return lambda value: type(value) is bool or type(value) is np.bool_
    items = [_checker(item) for item in spec["items"]]
    if kind == "tuple":
        return lambda value: (
            type(value) is tuple and len(value) == len(items) and all(c(v) for c, v in zip(items, value))
        )
    module, _, qualname = spec["class"].partition(":")
    cls = importlib.import_module(module)
    for part in qualname.split("."):
        cls = getattr(cls, part)
    return lambda value: type(value) is cls and all(c(v) for c, v in zip(items, value))


def _accepts(checks, args: tuple) -> bool:
    return len(args) == len(checks) and all(check(a) for check, a in zip(checks, args))


# --- the built module, loaded once per process ---

_loaded: dict[str, dict] = {}  # group -> {"module:function": [(compiled function, argument checks)]}


def _load(group: str) -> dict:
    found = _loaded.get(group)
    if found is not None:
        return found
    found = _loaded[group] = {}
    if os.environ.get(ENV_SWITCH, "1") == "0":
        return found
    directory = build_directory(group)
    manifest = directory / MANIFEST_FILE
    name = MODULE_NAME.format(group=group)
    library = next(directory.glob(f"{name}.*"), None)
    if not manifest.is_file() or library is None:
        return found  # not built for this tree (or being built): the JIT's
    if group == "flight_code":
        from estimator import c_library

        c_library.load()  # its symbols, globally, before the module that calls them by name loads
    try:
        exports = json.loads(manifest.read_text())
        spec = importlib.util.spec_from_file_location(name, library)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    except (OSError, ImportError, ValueError):
        # gone or cut short while read: another process's build() replaced it (it removes the
        # group's other builds) or an interrupted copy. The JIT's, the same bits, only slower
        return found
    for key, variants in exports.items():
        found[key] = [(getattr(module, export), [_checker(s) for s in specs]) for export, specs in variants]
    return found


def precompiled_available(group: str = "plain") -> bool:
    """Whether this process calls the group's ahead-of-time code (a build of this tree's sources exists)."""
    return bool(_load(group))


class Kernel:
    """One kernel: the ahead-of-time function for arguments of its compiled types, else the JIT's."""

    __slots__ = ("module", "name", "_variants", "_of", "_jit")

    def __init__(self, module: str, name: str):
        self.module, self.name = module, name
        self._variants, self._of = [], None  # the compiled variants, and the load they are of
        self._jit = None

    def jit(self):
        """The module's numba dispatcher (imports numba and the kernel module)."""
        if self._jit is None:
            self._jit = getattr(importlib.import_module(self.module), self.name)
        return self._jit

    def variants(self) -> list:
        """[(ahead-of-time function, argument checks)] of this kernel in the current load."""
        loaded = _load(GROUP_OF[self.module])
        if self._of is not loaded:
            self._variants, self._of = loaded.get(f"{self.module}:{self.name}", []), loaded
        return self._variants

    def __call__(self, *args):
        for function, checks in self.variants():
            if _accepts(checks, args):
                return function(*args)
        return self.jit()(*args)


class KernelModule(LazyModule):
    """A kernel module (estimator.lazy_module: imported when a name needs it) whose precompiled
    kernels are Kernels: the module is then imported only if a call needs its JIT dispatcher."""

    __slots__ = ("_kernels",)

    def __init__(self, module: str):
        super().__init__(module)
        self._kernels: dict[str, Kernel] = {}

    def __getattr__(self, name: str):
        if name not in PRECOMPILED.get(self._name, ()):
            return super().__getattr__(name)  # looked up in the module each time: a test may patch it
        kernel = self._kernels.get(name)
        if kernel is None:
            kernel = self._kernels[name] = Kernel(self._name, name)
        return kernel


def kernels_of(module: str) -> KernelModule:
    return KernelModule(module)


# --- the build (install time) ---


def build(group: str = "plain", quiet: bool = True) -> Path:
    """Compile the group's kernels ahead of time for the signatures their JIT dispatchers hold now
    (the warm-up has flown a closed-loop and a truth flight, so they hold what those call from
    Python), into build_directory(group); returns it. A kernel with no signature a Python caller
    used (or none of a type the checks describe) is left to the JIT: it is not in the manifest."""
    import warnings

    target = build_directory(group)
    if (target / MANIFEST_FILE).is_file():
        return target
    with warnings.catch_warnings():  # numba.pycc is "pending deprecation"; a replacement is not out
        warnings.simplefilter("ignore")
        from numba.pycc import CC

    target.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=".build-", dir=target.parent))
    try:
        cc = CC(MODULE_NAME.format(group=group))
        cc.output_dir = str(work)
        cc.verbose = not quiet
        manifest: dict[str, list] = {}
        for module_name, names in GROUPS[group].items():
            module = importlib.import_module(module_name)
            for name in names:
                dispatcher = getattr(module, name)
                variants = []
                for k, (args, result) in enumerate(dispatcher.overloads.items()):
                    try:  # the signatures Python calls; a compiled caller's (constants among them) are its own
                        specs = [_spec_of(a) for a in args]
                    except TypeError:
                        continue
                    export = f"{module_name.replace('.', '_')}__{name}__{k}"
                    cc.export(export, result.signature.return_type(*args))(dispatcher.py_func)
                    variants.append([export, specs])
                if variants:
                    manifest[f"{module_name}:{name}"] = variants
        if manifest:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                cc.compile()
        (work / MANIFEST_FILE).write_text(json.dumps(manifest, indent=1))
        try:
            os.replace(work, target)  # atomic: another process may build at once
        except OSError:
            if not (target / MANIFEST_FILE).is_file():
                raise
    finally:
        if work.exists():
            shutil.rmtree(work, ignore_errors=True)
    _loaded.pop(group, None)  # the next call loads the new build
    for old in target.parent.iterdir():  # earlier trees' builds of this group, and of no group
        ours = old.name.startswith(f"{group}-") or not any(old.name.startswith(f"{g}-") for g in GROUPS)
        if old != target and ours and not old.name.startswith(".build-"):
            shutil.rmtree(old, ignore_errors=True)
    return target


def build_all(quiet: bool = True) -> list[Path]:
    """Every group's build (sim.warm_up, after its flights)."""
    return [build(group, quiet) for group in GROUPS]
