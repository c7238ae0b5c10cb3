"""Subcommands about the flight computer's estimators: `estimators`, `q-schedule`, `estimate-log`."""

from __future__ import annotations


import math
import os
import time
from pathlib import Path

from sim.errors import TellsimError


def add_commands(sub, helpers) -> None:
    est = sub.add_parser("estimators", help="compare every estimator on the same flights and samples (open loop)")
    est.add_argument("--out", type=Path, default=Path("runs/estimators"), help="output directory")
    est.add_argument("--estimators", default=None, metavar="A,B,...", help="which (default: all; see --list)")
    est.add_argument("--scenarios", default=None, metavar="A,B,...", help="which (default: all; see --list)")
    est.add_argument("--seeds", type=helpers["positive_int"], default=1, metavar="N",
                     help="sensor-noise seeds per scenario, metrics averaged (default 1)")
    est.add_argument("--workers", type=helpers["positive_int"], default=min(4, os.cpu_count() or 1),
                     help="processes (default: up to 4)")
    est.add_argument("--sensors", type=Path, default=None, metavar="FILE", help="sensor suite TOML (default Tell 2018)")
    est.add_argument("--wind-speed", type=helpers["non_negative"], default=0.0, metavar="M_PER_S")
    est.add_argument("--rocket", type=Path, default=None, help="rocket description TOML (default: Tell)")
    est.add_argument("--no-offset-experiment", action="store_true", help="skip the thesis 4.1 offset experiment")
    est.add_argument("--no-plots", action="store_true")
    est.add_argument("--list", action="store_true", help="list estimators and scenarios and exit")

    qs = sub.add_parser("q-schedule", help="derive a time-varying process noise Q from truth flights (thesis 3.2.4)")
    qs.add_argument("--out", type=Path, required=True, help="estimator configuration TOML to write ([q_schedule])")
    qs.add_argument("--wind-speeds", default="0,4,8", metavar="A,B,...", help="truth flights to use (m/s)")
    qs.add_argument("--rocket", type=Path, default=None)
    qs.add_argument("--no-plots", action="store_true")


def _csv_list(text: str | None) -> list[str] | None:
    if text is None:
        return None
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise TellsimError(f"empty list: {text!r}")
    return items


def _nominal_truth(rocket_path: Path | None, wind_speed_mps: float = 0.0, seed: int = 1):
    from sim.model_files import DEFAULT_ROCKET, model_files
    from sim.rocket import load_rocket
    from sim.scenario import truth_scenario
    from sim.truth import fly_truth
    from sim.wind import Wind

    rocket = load_rocket(rocket_path or DEFAULT_ROCKET)
    scenario = truth_scenario(rocket, wind=Wind(speed_mps=wind_speed_mps), turbulence_seed=seed)
    with model_files(rocket) as files:
        record = fly_truth(files.jsbsim_root, files.model_name, scenario, None)
    return rocket, record


def run_estimators(args) -> int:
    from estimator.presets import DEFAULT_ESTIMATOR, PRESETS
    from sim.estimator_study import (TABLE_COLUMNS, markdown_table, offset_experiment, run_study, scenarios)
    from sim.results import staged_output, write_json
    from sim.sensors.suite import DEFAULT_SUITE, load_suite

    suite = load_suite(args.sensors or DEFAULT_SUITE)
    if args.list:
        print("estimators: " + ", ".join(PRESETS) + f" (default {DEFAULT_ESTIMATOR})")
        print("scenarios:  " + ", ".join(scenarios(suite)))
        return 0
    estimators = _csv_list(args.estimators) or list(PRESETS)
    names = _csv_list(args.scenarios)
    started = time.perf_counter()
    rocket, record = _nominal_truth(args.rocket, args.wind_speed)
    rows = run_study(suite, record, estimators, names, list(range(1, args.seeds + 1)), rocket.launch.elevation_m,
                     workers=args.workers)
    offsets = [] if args.no_offset_experiment else offset_experiment(suite, record, rocket.launch.elevation_m)
    wall = time.perf_counter() - started
    with staged_output(args.out) as staging:
        _write_rows_csv(staging / "estimators.csv", rows, TABLE_COLUMNS)
        text = (f"# Estimators on {rocket.name}, suite {suite.name}, {args.seeds} seed(s), "
                f"wind {args.wind_speed:g} m/s\n\nErrors from burnout to apogee; flops per 1 ms step counted "
                "from the code (mean over 1 s of coast, and the worst step).\n\n" + markdown_table(rows, TABLE_COLUMNS))
        if offsets:
            cols = ("estimator", "offset_factor", "offset_mps2", "mean_error_m", "median_error_m")
            _write_rows_csv(staging / "offset_experiment.csv", offsets, cols)
            text += "\n## Accelerometer offset (thesis 4.1)\n\n" + markdown_table(offsets, cols)
        (staging / "estimators.md").write_text(text)
        write_json(staging / "summary.json", {"suite": str(suite.source), "estimators": estimators,
                                              "rows": [{k: (v if not isinstance(v, float) or math.isfinite(v)
                                                            else None) for k, v in r.items()} for r in rows]})
        if not args.no_plots:
            from sim.estimate_plots import plot_comparison, plot_offset_experiment

            plot_comparison(rows, staging / "estimators.png",
                            f"{rocket.name}, suite {suite.name}: estimators x scenarios")
            if offsets:
                plot_offset_experiment(offsets, staging / "offset_experiment.png")
    print(markdown_table([r for r in rows if r["scenario"] == (names or ["nominal"])[0]], TABLE_COLUMNS), end="")
    print(f"{len(rows)} rows ({len(estimators)} estimators x {len(rows) // max(len(estimators), 1)} scenarios) "
          f"in {wall:.1f} s -> {args.out}/estimators.csv, estimators.md" + ("" if args.no_plots else ", estimators.png"))
    return 0


def _write_rows_csv(path: Path, rows: list[dict], columns) -> None:
    def fmt(v):
        return f"{v:.6g}" if isinstance(v, float) else str(v)

    lines = [",".join(columns)] + [",".join(fmt(r[c]) for c in columns) for r in rows]
    path.write_text("\n".join(lines) + "\n")


def run_q_schedule(args) -> int:
    from sim.q_schedule import plot_q_schedule, q_schedule, q_schedule_toml
    from sim.results import staged_output

    speeds = [float(x) for x in _csv_list(args.wind_speeds)]
    if any(not math.isfinite(s) or s < 0 for s in speeds):
        raise TellsimError("--wind-speeds must be non-negative numbers")
    records = [_nominal_truth(args.rocket, s)[1] for s in speeds]
    schedule = q_schedule(records)
    text = q_schedule_toml(schedule, f"truth flights at wind {', '.join(f'{s:g}' for s in speeds)} m/s")
    out = Path(args.out)
    with staged_output(out.parent if str(out.parent) else Path(".")) as staging:
        (staging / out.name).write_text(text)
        if not args.no_plots:
            plot_q_schedule(schedule, records, staging / (out.stem + ".png"),
                            labels=[f"truth, wind {s:g} m/s" for s in speeds])
    print(f"Q schedule: {len(schedule.time_s)} points over {schedule.time_s[-1]:.1f} s, jerk density "
          f"{min(schedule.jerk):.3g} .. {max(schedule.jerk):.3g} (m/s^3)^2/Hz -> {out}")
    return 0



