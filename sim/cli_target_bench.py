"""`tellsim target-bench`: flight code cross-compiled for the Cortex-M4F, run on an emulator over a
recorded closed-loop flight's samples, in float and in double (sim/target_bench.py)."""

from __future__ import annotations

import json
from pathlib import Path

DEFAULT_SOURCE = Path(__file__).resolve().parent.parent / "airbrake" / "c" / "examples" / "bang_bang.c"


def builds_asked(text: str) -> list[str]:
    """--precision's builds: `float`, `double`, `both`, or a comma-separated list of the first two."""
    from sim.errors import TellsimError

    names = [p.strip() for p in text.split(",") if p.strip()]
    names = ["float", "double"] if names == ["both"] else names
    if not names or any(p not in ("float", "double") for p in names):
        raise TellsimError(f"--precision takes float, double or both, got {text!r}")
    return names


def add_command(sub) -> None:
    tb = sub.add_parser("target-bench", help="instructions and cycles per 1 ms step on a Cortex-M4F (emulated)")
    tb.add_argument(
        "--flight-code",
        type=Path,
        default=None,
        metavar="SRC.c",
        help="a flight code source implementing airbrake/c/tellsim_flight.h, e.g. "
        f"{DEFAULT_SOURCE.relative_to(DEFAULT_SOURCE.parents[3])} (default: tellsim's own "
        "flight code, estimator/c and airbrake/c)",
    )
    tb.add_argument("--flight-code-config", default="", metavar="TEXT")
    tb.add_argument(
        "--precision", default="both", help="builds to measure: float, double, or both (float,double; the default)"
    )
    tb.add_argument(
        "--seconds",
        type=float,
        default=None,
        metavar="S",
        help="measure the first S seconds after ignition only (default: the whole flight; tellsim's own code "
        "in double takes about 6 minutes of emulation for it, in float about one)",
    )
    tb.add_argument("--seed", type=int, default=1)
    tb.add_argument("--out", type=Path, default=Path("runs/target-bench"))
    tb.add_argument("--no-plots", action="store_true", help="tellsim's own code: skip target_bench.png")


def run_target_bench(args) -> int:
    import math

    import numpy as np

    from sim.errors import TellsimError
    from sim.flight_code import HEADER, flight_code_from, fly_flight_code, site_of
    from sim.model_files import DEFAULT_ROCKET, model_files
    from sim.results import staged_output
    from sim.rocket import load_rocket
    from sim.scenario import truth_scenario
    from sim.sensors.suite import DEFAULT_SUITE, load_suite
    from sim.target_bench import BUDGET_CYCLES, CORE_HZ, bench, cross_compile, cross_compiler, sample_stream

    if args.seconds is not None and not (args.seconds > 0 and math.isfinite(args.seconds)):
        raise TellsimError(f"--seconds must be a positive number of seconds, got {args.seconds}")
    precisions = builds_asked(args.precision)
    if args.flight_code is None:
        cross_compiler()
        return _run_computer_bench(args, precisions)
    if args.flight_code.suffix != ".c":
        raise TellsimError("target-bench needs the flight code's C source (it is cross-compiled)")
    cross_compiler()
    code = flight_code_from(args.flight_code, args.flight_code_config)
    rocket = load_rocket(DEFAULT_ROCKET)
    suite = load_suite(DEFAULT_SUITE, truth_rate_hz=1000.0)
    scenario = truth_scenario(rocket)
    site = site_of(rocket, 100.0)
    with model_files(rocket) as files:
        flight = fly_flight_code(files.jsbsim_root, files.model_name, scenario, suite, args.seed, code, site, 0.01)
    step_times = np.asarray(flight.record.columns["time_s"])
    if args.seconds is not None:
        step_times = step_times[step_times <= args.seconds]
    stream = sample_stream(flight.samples, suite, step_times)
    results = []
    with staged_output(
        args.out, frozenset({"target_bench.json", *(f"{args.flight_code.stem}-{p}.elf" for p in ("float", "double"))})
    ) as staging:
        for real in precisions:
            build = cross_compile(args.flight_code, real, staging, HEADER.parent)
            results.append(bench(build, site, code.config, stream, step_times, 10))
        host_commands = flight.control["command"][: len(results[0]["commands"])] if results else []
        for r in results:
            n = min(len(r["commands"]), len(host_commands))
            r["commands_differing_from_host"] = int(
                np.count_nonzero(np.asarray(r["commands"][:n]) != host_commands[:n])
            )
            r.pop("commands")
        (staging / "target_bench.json").write_text(
            json.dumps(
                {
                    "source": str(args.flight_code),
                    "budget_cycles": BUDGET_CYCLES,
                    "core_hz": CORE_HZ,
                    "builds": results,
                },
                indent=2,
            )
            + "\n"
        )
    print(
        f"target-bench: {args.flight_code} on a Cortex-M4F at {CORE_HZ / 1e6:.0f} MHz (emulated), "
        f"{len(step_times)} steps of 1 ms"
    )
    print(
        f"  {'build':<7} {'instr mean':>10} {'instr worst':>11} {'cycles mean':>11} {'cycles worst':>12} "
        f"{'% of 84k (worst)':>17} {'code B':>7} {'RAM B':>6} {'commands != host':>17}"
    )
    for r in results:
        print(
            f"  {r['real']:<7} {r['instructions_mean']:10.0f} {r['instructions_worst']:11.0f} "
            f"{r['cycles_mean']:11.0f} {r['cycles_worst']:12.0f} {100 * r['budget_fraction_worst']:16.2f}% "
            f"{r['code_bytes']:7d} {r['ram_bytes']:6d} {r['commands_differing_from_host']:17d}"
        )
    print(f"  wrote       {args.out}/target_bench.json")
    return 0


def _run_computer_bench(args, precisions: list[str]) -> int:
    """tellsim's own flight code: its calls recorded in a closed-loop flight, replayed on the target."""
    from sim.closed_loop import closed_loop_flights
    from sim.flight_computer import default_flight
    from sim.results import staged_output
    from sim.target_bench import BUDGET_CYCLES, CORE_HZ
    from sim.target_bench_computer import cross_compile_computer, plot_cycles, recording, replay

    rocket, scenario, suite, setup = default_flight()
    with recording() as rec:
        closed_loop_flights(rocket, scenario, suite, args.seed, setup, "closed", compare=False)
    if args.seconds is not None:
        end = next(
            (i for i, (kind, inputs, _) in enumerate(rec.calls) if kind != "decision" and inputs[0][0] > args.seconds),
            len(rec.calls),
        )
        rec.calls = rec.calls[:end]
    names = frozenset(
        {"target_bench.json", "target_bench.png", *(f"tellsim_computer-{p}.elf" for p in ("float", "double"))}
    )
    results = []
    with staged_output(args.out, names) as staging:
        for real in precisions:
            results.append(replay(cross_compile_computer(real, staging), rec))
        if not args.no_plots:
            plot_cycles(results, staging / "target_bench.png")
        (staging / "target_bench.json").write_text(
            json.dumps(
                {
                    "source": "estimator/c, airbrake/c",
                    "budget_cycles": BUDGET_CYCLES,
                    "core_hz": CORE_HZ,
                    "seed": args.seed,
                    "builds": [{k: v for k, v in r.items() if k != "per_step"} for r in results],
                },
                indent=2,
            )
            + "\n"
        )
    print(
        f"target-bench: tellsim's flight code (estimator/c, airbrake/c) on a Cortex-M4F at {CORE_HZ / 1e6:.0f} MHz "
        f"(emulated), the calls of one closed-loop flight"
    )
    print(
        f"  {'build':<7} {'steps':>6} {'cycles/step mean':>16} {'worst':>9} {'estimator step mean':>19} "
        f"{'worst':>7} {'decision median':>15} {'worst':>9} {'worst % of 84k':>14} {'code B':>7} {'calls != host':>14}"
    )
    for r in results:
        unlike = sum(r["calls_unlike_host"].values())
        print(
            f"  {r['real']:<7} {r['flight_steps']:6d} {r['cycles_mean']:16.0f} {r['cycles_worst']:9.0f} "
            f"{r['estimator_step_cycles_mean']:19.0f} {r['estimator_step_cycles_worst']:7.0f} "
            f"{r['decision_cycles_median']:15.0f} {r['decision_cycles_worst']:9.0f} "
            f"{100 * r['budget_fraction_worst']:13.1f}% {r['code_bytes']:7d} {unlike:14d}"
        )
    print(f"  wrote       {args.out}/target_bench.json" + ("" if args.no_plots else " and target_bench.png"))
    return 0
