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
    est.add_argument(
        "--seeds",
        type=helpers["positive_int"],
        default=1,
        metavar="N",
        help="sensor-noise seeds per scenario, metrics averaged (default 1)",
    )
    est.add_argument(
        "--workers",
        type=helpers["positive_int"],
        default=min(4, os.cpu_count() or 1),
        help="processes (default: up to 4)",
    )
    est.add_argument("--sensors", type=Path, default=None, metavar="FILE", help="sensor suite TOML (default Tell 2018)")
    est.add_argument("--wind-speed", type=helpers["non_negative"], default=0.0, metavar="M_PER_S")
    est.add_argument("--rocket", type=Path, default=None, help="rocket description TOML (default: Tell)")
    est.add_argument("--no-offset-experiment", action="store_true", help="skip the thesis 4.1 offset experiment")
    est.add_argument("--no-plots", action="store_true")
    est.add_argument("--list", action="store_true", help="list estimators and scenarios and exit")
    est.add_argument(
        "--cycles",
        type=Path,
        default=None,
        metavar="JSON",
        help="target_bench.json of `tellsim target-bench` (tellsim's own code): adds the C estimator's measured "
        "Cortex-M4F cycles per step beside its counted flops",
    )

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


MEASURED_COLUMNS = ("m4f_float_cycles_per_step", "m4f_float_cycles_max_per_step")


def measured_cycles(path: Path) -> tuple[float, float]:
    """(mean, worst) float-build cycles per estimator step from a target_bench.json of tellsim's own
    flight code; a file that is not one is a TellsimError."""
    import json

    try:
        data = json.loads(path.read_text())
        build = next(b for b in data["builds"] if b["real"] == "float")
        mean, worst = float(build["estimator_step_cycles_mean"]), float(build["estimator_step_cycles_worst"])
    except OSError as exc:
        raise TellsimError(f"--cycles {path}: {exc.strerror or exc}") from None
    except (ValueError, KeyError, TypeError, StopIteration):
        raise TellsimError(
            f"--cycles {path}: not the target_bench.json of `tellsim target-bench` for tellsim's own code "
            "with a float build"
        ) from None
    return mean, worst


def run_estimators(args) -> int:
    from estimator.presets import DEFAULT_ESTIMATOR, PRESETS
    from sim.estimator_study import TABLE_COLUMNS, markdown_table, offset_experiment, run_study, scenarios
    from sim.results import staged_output, write_json
    from sim.sensors.suite import DEFAULT_SUITE, load_suite

    cycles = measured_cycles(args.cycles) if getattr(args, "cycles", None) is not None else None
    suite = load_suite(args.sensors or DEFAULT_SUITE)
    if args.list:
        print("estimators: " + ", ".join(PRESETS) + f" (default {DEFAULT_ESTIMATOR})")
        print("scenarios:  " + ", ".join(scenarios(suite)))
        return 0
    estimators = _csv_list(args.estimators) or list(PRESETS)
    names = _csv_list(args.scenarios)
    started = time.perf_counter()
    rocket, record = _nominal_truth(args.rocket, args.wind_speed)
    rows = run_study(
        suite,
        record,
        estimators,
        names,
        list(range(1, args.seeds + 1)),
        rocket.launch.elevation_m,
        workers=args.workers,
    )
    columns = TABLE_COLUMNS
    if cycles is not None:  # the C flight build is the default estimator's: the others have no measurement
        columns = (*TABLE_COLUMNS[:4], *MEASURED_COLUMNS, *TABLE_COLUMNS[4:])
        for row in rows:
            measured = cycles if row["estimator"] == DEFAULT_ESTIMATOR else (math.nan, math.nan)
            row.update(zip(MEASURED_COLUMNS, measured))
    offsets = [] if args.no_offset_experiment else offset_experiment(suite, record, rocket.launch.elevation_m)
    wall = time.perf_counter() - started
    with staged_output(args.out) as staging:
        _write_rows_csv(staging / "estimators.csv", rows, columns)
        measured_note = (
            f" Cycles per step measured on the emulated Cortex-M4F (float build of the C flight code, "
            f"{args.cycles}) for {DEFAULT_ESTIMATOR}, the estimator in C."
            if cycles is not None
            else ""
        )
        text = (
            f"# Estimators on {rocket.name}, suite {suite.name}, {args.seeds} seed(s), "
            f"wind {args.wind_speed:g} m/s\n\nErrors from burnout to apogee; flops per 1 ms step counted "
            "from the code (mean over 1 s of coast, and the worst step)."
            + measured_note
            + "\n\n"
            + markdown_table(rows, columns)
        )
        if offsets:
            cols = ("estimator", "offset_factor", "offset_mps2", "mean_error_m", "median_error_m")
            _write_rows_csv(staging / "offset_experiment.csv", offsets, cols)
            text += "\n## Accelerometer offset (thesis 4.1)\n\n" + markdown_table(offsets, cols)
        (staging / "estimators.md").write_text(text)
        write_json(
            staging / "summary.json",
            {
                "suite": str(suite.source),
                "estimators": estimators,
                "rows": [
                    {k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in r.items()}
                    for r in rows
                ],
            },
        )
        if not args.no_plots:
            from sim.estimate_plots import plot_comparison, plot_offset_experiment

            plot_comparison(
                rows, staging / "estimators.png", f"{rocket.name}, suite {suite.name}: estimators x scenarios"
            )
            if offsets:
                plot_offset_experiment(offsets, staging / "offset_experiment.png")
    print(markdown_table([r for r in rows if r["scenario"] == (names or ["nominal"])[0]], columns), end="")
    print(
        f"{len(rows)} rows ({len(estimators)} estimators x {len(rows) // max(len(estimators), 1)} scenarios) "
        f"in {wall:.1f} s -> {args.out}/estimators.csv, estimators.md" + ("" if args.no_plots else ", estimators.png")
    )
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
            plot_q_schedule(
                schedule, records, staging / (out.stem + ".png"), labels=[f"truth, wind {s:g} m/s" for s in speeds]
            )
    print(
        f"Q schedule: {len(schedule.time_s)} points over {schedule.time_s[-1]:.1f} s, jerk density "
        f"{min(schedule.jerk):.3g} .. {max(schedule.jerk):.3g} (m/s^3)^2/Hz -> {out}"
    )
    return 0


def add_log_command(sub, helpers) -> None:
    log = sub.add_parser("estimate-log", help="run an estimator on a real flight-computer log and compare")
    log.add_argument("log", type=Path, help="log directory (cats) or CSV file (csv)")
    log.add_argument(
        "--format",
        dest="log_format",
        choices=("cats", "csv", "rrc3", "altos"),
        default="cats",
        help="cats (a directory), csv (with --columns), or the CSV export of an RRC3 or of AltosUI",
    )
    log.add_argument(
        "--columns",
        default=None,
        metavar="MAPPING",
        help="csv: time=COL[:s|ms],pressure=COL[:pa|hpa|kpa],accel=COL[:mps2|g],height=COL[:m|ft]",
    )
    log.add_argument(
        "--estimator",
        default=None,
        metavar="NAME",
        help="estimator (default: the project's default; csv logs without gyro use 'offset')",
    )
    log.add_argument("--estimator-config", type=Path, default=None, metavar="FILE")
    log.add_argument(
        "--pad-elevation",
        type=helpers["finite"],
        default=0.0,
        metavar="M",
        help="launch site above sea level (default 0)",
    )
    log.add_argument(
        "--ground-temperature",
        type=helpers["finite"],
        default=None,
        metavar="K",
        help="air temperature at the pad (default: ISA at --pad-elevation; CATS logs "
        "record the board's temperature, not the air's)",
    )
    log.add_argument(
        "--accel-range",
        type=helpers["non_negative"],
        default=None,
        metavar="MPS2",
        help="accelerometer full scale (default: CATS 32 g)",
    )
    log.add_argument(
        "--gyro-range",
        type=helpers["non_negative"],
        default=None,
        metavar="RAD_S",
        help="gyroscope full scale; samples at it are dropped as saturated (default: the "
        "estimator's, 69.8 rad/s = 4000 deg/s)",
    )
    log.add_argument("--out", type=Path, default=Path("runs/log"), help="output directory")
    log.add_argument("--no-plots", action="store_true")


def run_estimate_log(args) -> int:
    from dataclasses import replace

    import numpy as np

    from sim.estimation import estimate_over
    from sim.flight_computer import estimator_configuration
    from sim.flight_logs import G0, parse_mapping, read_cats, read_format, read_generic_csv
    from sim.results import staged_output, write_columns_csv, write_json

    if args.log_format == "cats":
        if args.columns:
            raise TellsimError("--columns is for --format csv")
        log = read_cats(args.log)
        default_name = None
    elif args.log_format in ("rrc3", "altos"):
        if args.columns:
            raise TellsimError(f"--columns is for --format csv (--format {args.log_format} knows its columns)")
        log = read_format(args.log, args.log_format)
        default_name = "offset"
    else:
        if not args.columns:
            raise TellsimError("--format csv needs --columns time=COL,pressure=COL[:UNIT],...")
        log = read_generic_csv(args.log, parse_mapping(args.columns))
        default_name = "offset"
    config = estimator_configuration(args.estimator or default_name, args.estimator_config, args.pad_elevation)
    dt = float(np.median(np.diff(log.step_times_s)))
    isa_t = 288.15 - 0.0065 * args.pad_elevation
    config = replace(
        config,
        dt_s=dt,
        ground_temperature_k=args.ground_temperature or isa_t,
        accel_range_mps2=args.accel_range or 32 * G0,
        gyro_range_rad_s=args.gyro_range or config.gyro_range_rad_s,
    )
    if not any(s.kind == "gyroscope" for s in log.sensors) and config.projection != "axial":
        raise TellsimError(f"estimator {config.name} needs a gyroscope; this log has none (try --estimator offset)")
    pressure = log.samples["baro"]["pressure_pa"]
    if not np.any(np.isfinite(pressure) & (pressure > 0)):
        raise TellsimError(f"{args.log}: the log holds no valid pressure")
    est = estimate_over(config, log.sensors, log.samples, log.step_times_s)
    t, h = est.columns["time_s"], est.columns["h_m"]
    if est.events.get("launch_time_s") is None or not np.any(np.isfinite(h)):
        raise TellsimError(
            f"{args.log}: the estimator found no lift-off in the log (no climb in its pressure or acceleration)"
        )
    i = int(np.argmax(h))
    summary = {
        "log": str(args.log),
        "format": args.log_format,
        "estimator": config.name,
        "dt_s": dt,
        "apogee_m": float(h[i]),
        "apogee_time_s": float(t[i]),
        "events": est.events,
        "sensors": est.health,
    }
    if log.log_height is not None:
        tl, hl = log.log_height
        j = int(np.nanargmax(hl))
        summary.update(
            {
                "log_apogee_m": float(hl[j]),
                "log_apogee_time_s": float(tl[j]),
                "apogee_difference_m": float(h[i] - hl[j]),
                "apogee_time_difference_s": float(t[i] - tl[j]),
            }
        )
        up = (tl >= 0) & (tl <= tl[j])
        summary["rms_difference_to_apogee_m"] = float(np.sqrt(np.mean((np.interp(tl[up], t, h) - hl[up]) ** 2)))
    with staged_output(args.out) as staging:
        write_columns_csv(staging / "estimate.csv", est.columns)
        write_json(staging / "summary.json", summary)
        if not args.no_plots:
            from sim.estimate_plots import plot_log_estimate

            plot_log_estimate(est, log, staging / "estimate_log.png", f"{log.name}: estimator {config.name}")
    print(f"{log.name}: estimator {config.name} at {1 / dt:.0f} Hz")
    print(f"  apogee      {summary['apogee_m']:8.1f} m at {summary['apogee_time_s']:.2f} s")
    if "log_apogee_m" in summary:
        print(
            f"  log's own   {summary['log_apogee_m']:8.1f} m at {summary['log_apogee_time_s']:.2f} s "
            f"(difference {summary['apogee_difference_m']:+.1f} m, {summary['apogee_time_difference_s']:+.2f} s; "
            f"rms {summary['rms_difference_to_apogee_m']:.1f} m up to apogee)"
        )
    print(
        f"  wrote       {args.out}/ (estimate.csv, summary.json" + ("" if args.no_plots else ", estimate_log.png") + ")"
    )
    return 0
