"""Which source files a kernel's machine code depends on, and one digest of them.

numba compiles a kernel together with every kernel it calls and every module-level constant it
reads, wherever they are defined, but it checks only the defining file's hash before it reuses a
cached kernel: after an edit of a callee, the caller would run the old code. The digest here
covers the kernel's file and, transitively, every module of the same source tree that it imports
(at module level: what a kernel's code can be compiled from), plus the C flight code's headers for the
files that depend on estimator.c_library (their enums are compiled in as constants). It is
conservative: a module-level import that a kernel does not use still counts.

Only the text of import statements is read (no import, no execution), so this is cheap and
works for files that are not imported yet. A file's tree is the one its packages sit in (the
directory above the outermost one with an __init__.py), which holds however the project is installed.
"""

from __future__ import annotations

import hashlib
import os
import re
from functools import cache
from pathlib import Path

# `from a.b import c, d` (also relative: `from .x import y`) and `import a.b as c, d`
_FROM = re.compile(r"^[ \t]*from[ \t]+(\.*)([\w.]*)[ \t]+import[ \t]+(?:\(([^)]*)\)|([^\n]*))", re.MULTILINE)
_IMPORT = re.compile(r"^[ \t]*import[ \t]+([\w., \t]+)$", re.MULTILINE)

REPO = Path(__file__).resolve().parent.parent
# files whose constants come from the C headers, and those headers
HEADER_READERS = {REPO / "estimator" / "c_library.py"}
HEADER_DIRS = (REPO / "estimator" / "c", REPO / "airbrake" / "c")


def source_root(path: Path) -> Path:
    """The directory `path` is imported from: the parent of its outermost package (the directories
    above it that hold an __init__.py), as Python finds it whichever way it is installed."""
    root = path.parent
    while (root / "__init__.py").is_file():
        root = root.parent
    return root


@cache
def _module_file(root: Path, dotted: str) -> Path | None:
    top = dotted.partition(".")[0]
    if not top or not (os.path.isdir(os.path.join(root, top)) or os.path.isfile(os.path.join(root, top + ".py"))):
        return None  # not of this tree (numpy, math, ...)
    base = os.path.join(root, *dotted.split("."))
    for candidate in (base + ".py", os.path.join(base, "__init__.py")):
        if os.path.isfile(candidate):
            return Path(candidate)
    return None


def _package_of(root: Path, path: Path) -> list[str]:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return parts[:-1] if parts[-1] != "__init__" else parts[:-1]


_DEF = re.compile(r"^([ \t]*)(?:async[ \t]+)?def[ \t]")


def _outside_functions(text: str) -> str:
    """The lines of a module that are not inside a function body: what runs when it is imported
    (a kernel's code is compiled from module-level names; numba compiles no import statement, so an
    import inside a function cannot reach a kernel). A line at or left of a `def` ends its body."""
    kept = []
    inside: int | None = None  # the indentation of the def whose body this is
    for line in text.splitlines():
        stripped = line.lstrip()
        indent = len(line) - len(stripped)
        if inside is not None:
            if not stripped or stripped.startswith("#") or indent > inside:
                continue
            inside = None
        match = _DEF.match(line)
        if match:
            inside = len(match.group(1))
            continue
        kept.append(line)
    return "\n".join(kept)


@cache
def _imports(path: Path, root: Path, stamp: tuple) -> tuple[Path, ...]:
    """The files of `root`'s tree that `path` imports directly, with the packages on the way
    (`import a.b` runs a/__init__.py). `stamp` (mtime, size) keys the cache."""
    text = _outside_functions(path.read_text(encoding="utf-8", errors="replace"))
    names: list[str] = []
    for dots, module, in_parentheses, on_the_line in _FROM.findall(text):
        imported = (in_parentheses or on_the_line.split("#")[0]).replace("\n", " ")
        if dots:
            package = _package_of(root, path)
            up = len(dots) - 1
            base = package[: len(package) - up] if up else package
            module = ".".join([*base, module] if module else base)
        names.append(module)
        names.extend(f"{module}.{n.split()[0]}" for n in imported.split(",") if n.strip() and n.split()[0] != "#")
    for group in _IMPORT.findall(text):
        names.extend(n.split()[0] for n in group.split("#")[0].split(",") if n.strip())
    found = set()
    for name in names:
        parts = name.split(".")
        for k in range(1, len(parts) + 1):
            file = _module_file(root, ".".join(parts[:k]))
            if file is not None:
                found.add(file)
    found.discard(path)
    return tuple(sorted(found))


def dependencies(path: Path) -> list[Path]:
    """`path` and every file of its source tree it imports, transitively, sorted; the C headers
    when estimator.c_library is among them."""
    path = Path(path).resolve()
    root = source_root(path)
    seen = {path}
    # importing a module runs its packages' __init__.py first
    seen.update(p / "__init__.py" for p in path.parents if root in p.parents and (p / "__init__.py").is_file())
    todo = sorted(seen)
    while todo:
        file = todo.pop()
        st = file.stat()
        for dep in _imports(file, root, (st.st_mtime_ns, st.st_size)):
            if dep not in seen:
                seen.add(dep)
                todo.append(dep)
    if seen & HEADER_READERS:
        for directory in HEADER_DIRS:
            seen.update(directory.glob("*.h"))
    return sorted(seen)


@cache
def _file_hash(path: Path, stamp: tuple) -> bytes:
    return hashlib.sha256(path.read_bytes()).digest()


def dependency_digest(path: Path) -> str:
    """SHA-256 over the relative names and the hashes of dependencies(path)."""
    path = Path(path).resolve()
    root = source_root(path)
    digest = hashlib.sha256()
    for file in dependencies(path):
        name = file.relative_to(root) if root in file.parents else file
        st = file.stat()
        digest.update(Path(name).as_posix().encode() + b"\0" + _file_hash(file, (st.st_mtime_ns, st.st_size)))
    return digest.hexdigest()
