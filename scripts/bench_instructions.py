"""Benchmark: the instructions a campaign flight executes, against JSBSim stepping Tell alone,
counted by valgrind's callgrind. The counts are the same from run to run to a few parts in ten
thousand, where this VM's timing drifts by up to 1.8x within minutes, so a change of a few per
cent shows in one run. (Wall time adds what counts do not see, mostly caches; bench_campaign.py
measures that.)

One child script runs three times under callgrind, each time after the same warm-up (two campaign
flights, so that every module, kernel and cache is loaded, and the bare models built):
  - the warm-up alone;
  - then N serial campaign flights (closed loop, no oracle twin: bench_campaign.py's flights);
  - then K bare runs of JSBSim from Python, fdm.run() for the nominal flight's steps with the
    motor lit (bench_campaign.py's floor, scripts.bench_truth.jsbsim_alone).
The second run less the first, over N, is a flight; the third less the first, over K, is JSBSim
alone. A table splits both by the shared object the instructions ran in (JSBSim; the C math
library; the compiled kernels; the C flight code; Python, numpy and the C library).

    .venv/bin/python scripts/bench_instructions.py [--flights 3] [--bare 2] [--tree PATH]

--tree counts another checkout's code (its packages first on the path, its caches warm) with this
script, for before/after figures. Needs valgrind; the three runs go side by side on the machine's
cores and take a few minutes (about 25 s a counted flight and 2 min of start-up each).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
WARM_UP_FLIGHTS = (100, 101)  # indices outside the counted flights' 0..N-1
# what a shared object is to a reader of the table, by the start of its file name
PARTS = (
    ("JSBSim (its library and the C++ library it calls)", ("_jsbsim", "libstdc++")),
    ("libm, the C math library (JSBSim's; the flight code's)", ("libm.so",)),
    ("the compiled kernels (numba, ahead of time and JIT)", ("tellsim_precompiled", "???")),
    ("the C flight code (estimator, predictor, decision)", ("libtellsim_computer",)),
    ("Python", ("libpython", "python3")),
    ("numpy (its random numbers included)", ("_multiarray", "_generator", "_pcg64", "bit_generator", "_bounded")),
    ("the C library (malloc, memcpy, strings)", ("libc.so",)),
)
OBJECT = re.compile(r"ob=\((\d+)\)(.*)")  # a compressed name: "ob=(id) name" (or cob=), then "ob=(id)"


def child(root: Path, flights: int, bare: int, models: int) -> None:
    """The script callgrind counts: the warm-up (with `models` bare models built, in every run, so
    that their building cancels), then the flights or the bare runs."""
    sys.path.insert(0, str(root))
    from scripts.bench_truth import ignited_model, truth_recording
    from sim.campaign import CampaignSpec, run_campaign
    from sim.model_files import DEFAULT_ROCKET
    from sim.rocket import load_rocket

    spec = CampaignSpec.default(seed=2, mode="closed", with_oracle=False)
    list(run_campaign(spec, list(WARM_UP_FLIGHTS), workers=1))
    _, steps = truth_recording(load_rocket(DEFAULT_ROCKET))
    built = [ignited_model() for _ in range(models)]
    rows = list(run_campaign(spec, list(range(flights)), workers=1))
    if any(row["status"] != "ok" for row in rows):
        sys.exit("a counted flight failed")
    for fdm in built[:bare]:
        for _ in range(steps):
            fdm.run()
    print(f"steps {steps}")


def counted(root: Path, flights: int, bare: int, models: int, out: Path) -> tuple[int, Counter, int]:
    """(total instructions, instructions by shared object, the nominal flight's steps) of one child
    run under callgrind."""
    # one BLAS thread: OpenBLAS's idle threads spin, a few million instructions that vary by run
    env = dict(os.environ, PYTHONPATH=str(root), PYTHONHASHSEED="0", OPENBLAS_NUM_THREADS="1")
    done = subprocess.run(
        [
            "valgrind",
            "--tool=callgrind",
            f"--callgrind-out-file={out}",
            sys.executable,
            str(Path(__file__).resolve()),
            "--child",
            str(root),
            str(flights),
            str(bare),
            str(models),
        ],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
    )
    steps = re.search(r"^steps (\d+)$", done.stdout, re.MULTILINE)
    if done.returncode != 0 or steps is None:
        sys.exit(f"the counted run failed: {done.stderr.strip().splitlines()[-1:] or done.returncode}")
    with open(out) as profile:
        total, by_object = by_shared_object(profile)
    return total, by_object, int(steps.group(1))


def by_shared_object(profile) -> tuple[int, Counter]:
    """A callgrind profile's lines (its file format, "Callgrind Format Specification" in valgrind's
    manual) as (its total, the instructions each shared object's code executed itself, by file
    name). A cost line counts for the object of the last `ob=` line, except the one after each
    `calls=` line, which is that call's inclusive cost (counted in the callee already). Object ids
    are named where first used, by `ob=` or by a call's `cob=`."""
    names: dict[str, str] = {}
    current, total, after_call = "???", 0, False
    by_object: Counter = Counter()
    for line in profile:
        if line.startswith(("ob=", "cob=")):  # a call's object may name an id first
            m = OBJECT.match(line, line.index("=") - 2)
            key, name = (m.group(1), m.group(2).strip()) if m else (None, line[line.index("=") + 1 :].strip())
            if key is not None and name:
                names[key] = name
            if line.startswith("ob="):
                current = Path(names.get(key, name) if key is not None else name).name or "???"
        elif line.startswith("calls="):
            after_call = True
        elif line.startswith(("summary:", "totals:")):
            total = int(line.split()[1])
        elif line[:1].isdigit() or line[:1] in "+-*":
            if after_call:
                after_call = False
                continue
            fields = line.split()
            if len(fields) >= 2:
                by_object[current] += int(fields[1])
    return total, by_object


def part_of(name: str) -> str:
    for part, prefixes in PARTS:
        if name.startswith(prefixes):
            return part
    return "the rest (other extensions, the loader, the kernel)"


def report(base: tuple, flights_run: tuple, bare_run: tuple, flights: int, bare: int) -> str:
    """The table: a flight and JSBSim alone, their ratio, and both split into parts (JSBSim's own
    string compares, for one, are in the C library's line in both columns)."""
    (t0, o0, steps), (t1, o1, _), (t2, o2, _) = base, flights_run, bare_run
    flight, alone = (t1 - t0) / flights, (t2 - t0) / bare
    lines = [
        f"a closed-loop campaign flight  {flight / 1e6:8.1f} M instructions (mean of {flights})",
        f"JSBSim alone, {steps} steps  {alone / 1e6:8.1f} M instructions (mean of {bare})",
        f"flight / JSBSim alone          {flight / alone:8.3f}",
        "",
        f"{'part':66s} {'flight, M':>10s} {'x JSBSim alone':>15s} {'JSBSim alone, M':>16s}",
    ]
    parts: Counter = Counter()
    floor: Counter = Counter()
    for name in set(o0) | set(o1) | set(o2):
        parts[part_of(name)] += (o1[name] - o0[name]) / flights
        floor[part_of(name)] += (o2[name] - o0[name]) / bare
    for part, value in parts.most_common():
        lines.append(f"{part:66s} {value / 1e6:10.1f} {value / alone:15.3f} {floor[part] / 1e6:16.1f}")
    return "\n".join(lines)


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        child(Path(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]))
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flights", type=int, default=3)
    parser.add_argument("--bare", type=int, default=2)
    parser.add_argument("--tree", type=Path, default=REPO, help="the checkout whose code is counted")
    parser.add_argument("--keep", type=Path, help="a directory to keep callgrind's files in (for callgrind_annotate)")
    args = parser.parse_args()
    if args.flights < 1 or args.bare < 1:
        parser.error("--flights and --bare must be at least 1")
    if shutil.which("valgrind") is None:
        sys.exit("bench_instructions.py needs valgrind (its callgrind tool)")
    tree = args.tree.resolve()
    if not (tree / "sim" / "campaign.py").is_file():
        sys.exit(f"not a tellsim checkout: {tree}")
    plan = (("base", 0, 0), ("flights", args.flights, 0), ("bare", 0, args.bare))
    with tempfile.TemporaryDirectory() as work, ThreadPoolExecutor(max_workers=min(3, os.cpu_count() or 1)) as pool:
        keep = args.keep or Path(work)
        keep.mkdir(parents=True, exist_ok=True)
        runs = list(pool.map(lambda run: counted(tree, run[1], run[2], args.bare, keep / f"{run[0]}.out"), plan))
    print(f"{tree}\n" + report(*runs, args.flights, args.bare))


if __name__ == "__main__":
    main()
