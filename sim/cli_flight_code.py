"""`tellsim fly --flight-code LIB`: a closed-loop flight with a team's flight computer (sim/flight_code.py)."""

from __future__ import annotations

import time
from pathlib import Path


def add_precision_argument(parser) -> None:
    parser.add_argument(
        "--flight-precision",
        choices=("double", "float"),
        default=None,
        help="the precision tellsim's C flight code is built in: double (default) or float, IEEE "
        "single as on the Cortex-M4F's FPU (sets TELLSIM_FLIGHT_REAL)",
    )


def add_arguments(fly) -> None:
    add_precision_argument(fly)
    add_code_arguments(fly)


def add_code_arguments(fly) -> None:
    """--flight-code and its options (fly, score, tune)."""
    fly.add_argument(
        "--flight-code",
        type=Path,
        default=None,
        metavar="LIB.so|SRC.c",
        help="fly this flight computer (the C ABI of airbrake/c/tellsim_flight.h) instead of tellsim's; "
        "a .c file is compiled with the machine's C compiler",
    )
    fly.add_argument("--flight-code-config", default="", metavar="TEXT", help="text passed to the library's ts_init")
    fly.add_argument(
        "--flight-code-timeout",
        type=float,
        default=120.0,
        metavar="S",
        help="a flight-code flight that takes longer has failed (default 120 s)",
    )
    fly.add_argument(
        "--flight-code-define",
        action="append",
        default=[],
        metavar="NAME[=VALUE]",
        help="a macro for compiling a .c flight code (repeatable), e.g. TS_REAL_FLOAT",
    )


def plot_flight_code(result, path: Path, title: str, target_m: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    c, truth = result.control, result.record.columns
    fig, (ah, av, ab) = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    ah.plot(truth["time_s"], truth["altitude_agl_m"], color="k", lw=1.5, label="truth (geometric)")
    ah.plot(c["time_s"], c["height_agl_m"], color="tab:blue", lw=1.0, label="flight code's height")
    ah.plot(c["time_s"], c["predicted_apogee_m"], color="tab:orange", lw=1.0, label="flight code's predicted apogee")
    ah.axhline(target_m, color="0.4", ls=":", lw=1.0, label=f"target {target_m:.0f} m")
    ah.set_ylabel("height AGL [m]")
    ah.legend(loc="lower right")
    av.plot(truth["time_s"], -truth["v_down_mps"], color="k", lw=1.5, label="truth")
    av.plot(c["time_s"], c["vertical_speed_mps"], color="tab:blue", lw=1.0, label="flight code")
    av.set_ylabel("vertical speed [m/s]")
    av.legend(loc="upper right")
    ab.step(c["time_s"], c["command"], where="post", color="tab:blue", lw=1.0, label="command")
    ab.plot(truth["time_s"], truth["airbrake_pos"], color="tab:orange", lw=1.2, label="position")
    ab.set_ylabel("airbrake deployment")
    ab.set_xlabel("time since ignition [s]")
    ab.set_ylim(-0.05, 1.05)
    ab.legend(loc="upper right")
    for ax in (ah, av, ab):
        ax.grid(alpha=0.3)
    height_error = np.interp(c["time_s"], truth["time_s"], truth["altitude_agl_m"]) - c["height_agl_m"]
    ah.set_title(f"{title}\nheight error at apogee {height_error[np.argmax(c['height_agl_m'])]:+.1f} m")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fly_with_flight_code(args, rocket, scenario, suite) -> int:

    from sim.closed_loop import closed_loop_summary
    from sim.errors import TellsimError
    from sim.flight_code import flight_code_from, fly_flight_code, site_of
    from sim.loop import check_controller_rate, fly
    from sim.mismatch import true_rocket
    from sim.model_files import model_files
    from sim.official_altimeter import official_reading
    from sim.results import (
        FLY_RESULT_NAMES,
        staged_output,
        write_columns_csv,
        write_json,
    )

    if args.mode != "closed":
        raise TellsimError("--flight-code flies a closed loop (--mode closed): the library is the flight computer")
    if not rocket.has_airbrakes:
        raise TellsimError(f"{rocket.source} has no [airbrakes]: a closed loop has nothing to control")
    if args.mavlink or args.tlog:
        raise TellsimError("--mavlink and --tlog stream tellsim's own flight computer, not --flight-code")
    check_controller_rate(args.controller_rate)
    code = flight_code_from(
        args.flight_code, args.flight_code_config, args.flight_code_timeout, tuple(args.flight_code_define)
    )
    site = site_of(rocket, args.controller_rate)
    delay = args.delay if args.delay is not None else 1.0 / args.controller_rate
    started = time.perf_counter()
    with model_files(true_rocket(rocket, args.impulse_scale, args.drag_scale)) as files:
        main = fly_flight_code(files.jsbsim_root, files.model_name, scenario, suite, args.seed, code, site, delay)
        results = {"closed": main}
        if not args.no_compare:
            results["unbraked"] = fly(files.jsbsim_root, files.model_name, scenario, "truth")
    for result in results.values():
        result.official = official_reading(
            result.record, rocket, scenario.atmosphere, args.seed, args.altimeter_product, args.transients, None
        )
    summary = closed_loop_summary(results, rocket, "closed", args.scoring)
    summary.update(
        {
            "mode": "closed",
            "flight_code": str(code.library),
            "flight_code_config": code.config,
            "sensor_suite": str(suite.source),
            "seed": args.seed,
            "wind_speed_mps": args.wind_speed,
            "wind_from_deg": args.wind_from,
            "wall_time_s": time.perf_counter() - started,
        }
    )
    title = f"{rocket.description} - flight code {code.name}"
    with staged_output(args.out, FLY_RESULT_NAMES) as staging:
        write_json(staging / "summary.json", summary)
        write_columns_csv(staging / "truth.csv", main.record.columns)
        write_columns_csv(staging / "altimeter.csv", main.official.samples)
        write_columns_csv(staging / "control.csv", {k: v for k, v in main.control.items() if k != "state"})
        (staging / "sensors").mkdir()
        for sensor_id, columns in main.samples.items():
            write_columns_csv(staging / "sensors" / f"{sensor_id}.csv", columns)
        if not args.no_plots:
            from sim.plots import plot_ground_track, plot_truth_overview

            plot_truth_overview(main.record, staging / "flight.png", title, rocket.target_apogee_agl_m, main.official)
            plot_ground_track(main.record, staging / "ground_track.png", title, None)
            plot_flight_code(main, staging / "flight_code.png", title, rocket.target_apogee_agl_m)
        written = sorted(p.name + ("/" if p.is_dir() else "") for p in staging.iterdir())
    from sim.cli import _print_apogee

    print(f"{rocket.name}: closed loop, flight code {code.label}")
    _print_apogee(summary)
    if "points_unbraked" in summary:
        print(
            f"  unbraked    {summary['apogee_unbraked_official_agl_m']:8.1f} m official, "
            f"{summary['points_unbraked']:.1f} points (the airbrakes win {summary['points_won_by_airbrakes']:+.1f})"
        )
    print(
        f"  brakes      {summary['brake_travel_strokes']:8.2f} strokes of travel, "
        f"{summary['brake_reversals']} reversals"
    )
    print(f"  wrote       {args.out}/ ({', '.join(written)}) in {summary['wall_time_s']:.2f} s")
    return 0
