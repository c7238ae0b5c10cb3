"""`tellsim`: the command line. The CLI modules (cli*.py) are the only ones that print.

    tellsim fly [--mode closed|oracle|open|truth] --out DIR   one flight, its results and plots
    tellsim estimators | estimate-log | q-schedule            the estimator family (cli_estimators)
    tellsim score | tune                                      campaigns and co-tuning (cli_campaign)
    tellsim replay FILE.tlog --mavlink CONN                   re-stream recorded telemetry
    tellsim fit-noise LOG --out FILE                          AR noise models from a real log
    tellsim build [--rocket FILE] [--check]                   write/check the JSBSim files of a rocket

Bad input ends with one line `tellsim: error: ...` on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import time
from pathlib import Path

from estimator import precision
from estimator.errors import FlightCodeBuildError
from sim.errors import TellsimError

EXIT_BAD_INPUT = 2
MODES = ("closed", "oracle", "open", "truth")
SCORINGS = ("official", "geometric")


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit status 2."""

    def error(self, message: str):  # noqa: D401 - argparse's signature
        words = self.prog.split()  # "tellsim" or "tellsim fly"
        hint = f"tellsim {words[-1]} --help" if len(words) > 1 else "tellsim --help"
        sys.stderr.write(f"tellsim: error: {message} (see '{hint}')\n")
        sys.exit(EXIT_BAD_INPUT)


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def _non_negative(text: str) -> float:
    value = _finite(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {text!r}")
    return value


def _deployment(text: str) -> float:
    value = _finite(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"deployment must be within 0..1, got {text!r}")
    return value


def _speed(text: str) -> float | None:
    if text == "max":
        return None
    value = _finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"speed must be positive or 'max', got {text!r}")
    return value


def _positive_float(text: str) -> float:
    value = _finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return value


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {text!r}")
    return value


def _positive_int(text: str) -> int:
    value = _non_negative_int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text!r}")
    return value


def _system_id(text: str) -> int:
    value = _positive_int(text)
    if value > 255:
        raise argparse.ArgumentTypeError(f"a MAVLink system id is 1..255, got {text!r}")
    return value


def _percentile(text: str) -> float:
    value = _finite(text)
    if not 0.0 <= value <= 100.0:
        raise argparse.ArgumentTypeError(f"must be a percentile within 0..100, got {text!r}")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed must be a whole number, got {text!r}") from None
    if not 0 <= value < 2**31:
        raise argparse.ArgumentTypeError(f"seed must be within 0..2^31-1, got {text!r}")
    return value


def _parser() -> argparse.ArgumentParser:
    from sim.paths import DEFAULT_ROCKET

    parser = _Parser(prog="tellsim", description="Flight co-simulation of a competition sounding rocket.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    fly = sub.add_parser("fly", help="fly one flight and write its results and plots")
    parser.fly_parser = fly
    fly.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help="run configuration TOML ([fly] table; flags override it); see sim/configs/fly.toml",
    )
    fly.add_argument(
        "--print-config",
        action="store_true",
        help="print the effective configuration as TOML and exit (save it, fly it again with --config)",
    )
    fly.add_argument(
        "--mode",
        choices=MODES,
        default="closed",
        help="closed (default): sensors -> estimator -> airbrake controller -> JSBSim; oracle: the "
        "controller fed the true state; open: sensors (and --estimator) without control; "
        "truth: JSBSim alone (brakes stowed unless --brakes)",
    )
    fly.add_argument(
        "--controller",
        choices=("predictive", "pid", "bang_bang"),
        default="predictive",
        help="closed/oracle: airbrake controller (default predictive)",
    )
    fly.add_argument(
        "--controller-rate", type=_positive_float, default=100.0, metavar="HZ", help="controller rate (default 100 Hz)"
    )
    fly.add_argument(
        "--delay",
        type=_non_negative,
        default=None,
        metavar="S",
        help="decision -> actuator delay (default one controller period)",
    )
    fly.add_argument(
        "--hold-deadband",
        type=_non_negative,
        default=None,
        metavar="M",
        help="predictive: hold the brakes while the predicted apogee is within M of the target "
        "(default: the controller's, see airbrake/controllers.py)",
    )
    fly.add_argument(
        "--hold-authority",
        type=_non_negative,
        default=None,
        metavar="M",
        help="predictive: hold the brakes while full brakes would change the apogee by less than M",
    )
    fly.add_argument(
        "--mach-limit",
        type=_positive_float,
        default=0.8,
        metavar="M",
        help="brakes stay closed above this estimated Mach (default 0.8)",
    )
    fly.add_argument(
        "--drag-scale",
        type=_positive_float,
        default=1.0,
        metavar="X",
        help="true drag / the flight computer's (model mismatch; default 1)",
    )
    fly.add_argument(
        "--impulse-scale",
        type=_positive_float,
        default=1.0,
        metavar="X",
        help="true motor impulse / nominal (default 1)",
    )
    fly.add_argument(
        "--mavlink",
        default=None,
        metavar="CONNECTION",
        help="closed/oracle: stream MAVLink 2 telemetry after the flight is simulated, e.g. "
        "udpout:127.0.0.1:14550 (also writes DIR/flight.tlog)",
    )
    fly.add_argument(
        "--speed",
        type=_speed,
        default=1.0,
        metavar="X|max",
        help="telemetry pacing: X times real time, or max (default 1)",
    )
    fly.add_argument("--tlog", type=Path, default=None, metavar="FILE", help="closed/oracle: write a MAVLink .tlog")
    fly.add_argument("--system-id", type=_system_id, default=1, help="MAVLink system id 1..255 (default 1)")
    fly.add_argument(
        "--telemetry-rate",
        type=_positive_float,
        default=20.0,
        metavar="HZ",
        help="rate of the position, attitude and brake messages (default 20 Hz)",
    )
    fly.add_argument(
        "--signing-key",
        type=Path,
        default=None,
        metavar="FILE",
        help="sign the telemetry (MAVLink 2) with this 32-byte key (raw or hex)",
    )
    fly.add_argument(
        "--signing-passphrase", default=None, metavar="TEXT", help="sign the telemetry with SHA-256(TEXT) as the key"
    )
    fly.add_argument(
        "--no-compare", action="store_true", help="closed/oracle: skip the unbraked and oracle comparison flights"
    )
    fly.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SENSOR:KIND@T[-T_END][=VALUE]",
        help="add a sensor fault (repeatable); kinds dropout, stuck, bias_step, spikes, nan, "
        "saturation; e.g. baro1:stuck@5, accel:bias_step@4=0.5",
    )
    fly.add_argument(
        "--fail",
        action="append",
        default=[],
        metavar="SENSOR@TIME_S",
        help="the sensor stops giving samples from TIME_S (repeatable; same as SENSOR:dropout@TIME_S)",
    )
    fly.add_argument(
        "--estimator",
        default=None,
        metavar="NAME",
        help="open mode: run this flight-computer estimator on the samples (see 'tellsim estimators "
        "--list'); writes estimate.csv and estimate.png",
    )
    fly.add_argument(
        "--estimator-config",
        type=Path,
        default=None,
        metavar="FILE",
        help="TOML overriding the estimator's configuration (noise, gates, Q schedule)",
    )
    fly.add_argument(
        "--sensors",
        type=Path,
        default=None,
        metavar="FILE",
        help="sensor suite TOML for --mode open (default: Tell 2018)",
    )
    fly.add_argument("--out", type=Path, default=Path("runs/flight"), help="output directory (default runs/flight)")
    fly.add_argument("--rocket", type=Path, default=DEFAULT_ROCKET, help="rocket description TOML (default: Tell)")
    fly.add_argument(
        "--brakes",
        type=_deployment,
        default=None,
        metavar="X",
        help="truth mode: hold the airbrakes at deployment X (0..1) from burnout on",
    )
    from sim import cli_flight_code

    cli_flight_code.add_arguments(fly)
    fly.add_argument(
        "--brakes-schedule",
        type=Path,
        default=None,
        metavar="CSV",
        help="truth mode: replay a deployment history, rows of time_s since ignition, deployment 0..1",
    )
    fly.add_argument(
        "--wind-speed",
        type=_non_negative,
        default=0.0,
        metavar="M_PER_S",
        help="wind speed at the reference height (default 0)",
    )
    fly.add_argument(
        "--wind-from",
        type=_finite,
        default=0.0,
        metavar="DEG",
        help="direction the wind blows from, degrees from north (default 0)",
    )
    fly.add_argument(
        "--wind-reference-height",
        type=_finite,
        default=10.0,
        metavar="M",
        help="height of --wind-speed above ground (default 10 m)",
    )
    fly.add_argument(
        "--wind-exponent",
        type=_non_negative,
        default=1.0 / 7.0,
        metavar="ALPHA",
        help="power-law wind profile exponent; 0 = uniform with height (default 1/7)",
    )
    fly.add_argument(
        "--turbulence", type=int, default=0, metavar="SEVERITY", help="JSBSim Tustin turbulence severity 0 (off) .. 7"
    )
    fly.add_argument(
        "--rail-elevation",
        type=_finite,
        default=None,
        metavar="DEG",
        help="rail elevation above horizontal (default: the rocket file's)",
    )
    fly.add_argument(
        "--rail-azimuth",
        type=_finite,
        default=None,
        metavar="DEG",
        help="rail azimuth from north (default: the rocket file's)",
    )
    fly.add_argument(
        "--ground-temperature",
        type=_finite,
        default=None,
        metavar="K",
        help="air temperature at the pad in kelvin (default: the campaign's mean launch day at "
        "Spaceport America, 300.1 K; sim/configs/dispersions.toml)",
    )
    fly.add_argument(
        "--ground-pressure",
        type=_finite,
        default=None,
        metavar="PA",
        help="air pressure at the pad in pascal (default: ISA at the pad + 540 Pa, the mean day's)",
    )
    fly.add_argument(
        "--lapse-rate",
        type=_finite,
        default=None,
        metavar="K_PER_M",
        help="temperature lapse rate, K per m, positive = cooler aloft (default: the mean day's "
        "0.00836; ISA is 0.0065)",
    )
    fly.add_argument(
        "--isa",
        action="store_true",
        help="fly the ISA day at the pad instead (the default before the official altimeter)",
    )
    fly.add_argument(
        "--scoring",
        choices=SCORINGS,
        default="official",
        help="official (default): points from the COTS altimeter's reading, and the flight computer "
        "aims at it; geometric: from the geometric apogee, aimed at it (the old behaviour)",
    )
    fly.add_argument(
        "--altimeter",
        default=None,
        metavar="PRODUCT",
        help="the official altimeter: rrc3, altos or a product .toml (default: the rocket file's "
        "[official_altimeter], rrc3 for Tell)",
    )
    fly.add_argument(
        "--ejection-transients",
        choices=("on", "off"),
        default=None,
        help="record the ejection's bay pressure transients (Juno III's) on the official altimeter "
        "(default: the rocket file's, off for Tell)",
    )
    fly.add_argument(
        "--pad-time", type=_non_negative, default=1.0, metavar="S", help="time on the pad before ignition (default 1 s)"
    )
    fly.add_argument("--seed", type=_seed, default=1, help="random seed (turbulence) (default 1)")
    fly.add_argument(
        "--fail-drogue",
        action="store_true",
        help="the drogue fires but does not open (a recovery fault): the flight is not recovered",
    )
    fly.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    fly.add_argument(
        "--csv-digits",
        type=int,
        choices=range(6, 18),
        default=9,
        metavar="N",
        help="significant digits of every CSV number (6-17, default 9; 17 writes every bit)",
    )

    fit = sub.add_parser("fit-noise", help="fit per-phase AR noise models from a real flight log")
    fit.add_argument(
        "log_dir", type=Path, help="log directory (cats: baro.csv, imu.csv, flightInfo.csv; rrc3: cots_altimeter.csv)"
    )
    fit.add_argument(
        "--format", dest="log_format", choices=("cats", "rrc3"), default="cats", help="log format (default cats)"
    )
    fit.add_argument("--out", type=Path, required=True, help="noise model TOML to write")
    fit.add_argument("--source", default=None, help="provenance line for the TOML (default: the log path)")
    fit.add_argument("--max-order", type=_non_negative_int, default=12, help="highest AR order tried (default 12)")

    from sim import cli_estimators

    helpers = {
        "positive_int": _positive_int,
        "non_negative": _non_negative,
        "finite": _finite,
        "positive_float": _positive_float,
        "percentile": _percentile,
    }
    cli_estimators.add_commands(sub, helpers)
    cli_estimators.add_log_command(sub, helpers)
    from sim import cli_campaign

    cli_campaign.add_commands(sub, {**helpers, "seed": _seed})
    cli_campaign.add_tune_command(sub, {**helpers, "seed": _seed})

    replay = sub.add_parser("replay", help="re-stream a recorded .tlog to a ground station")
    replay.add_argument("tlog", type=Path)
    replay.add_argument("--mavlink", required=True, metavar="CONNECTION")
    replay.add_argument("--speed", type=_speed, default=1.0, metavar="X|max")

    from sim import cli_rocket

    cli_rocket.add_command(sub, _Parser)
    from sim import cli_compare, cli_target_bench

    cli_compare.add_command(sub)
    cli_target_bench.add_command(sub)

    build = sub.add_parser("build", help="write the JSBSim files of a rocket description")
    build.add_argument("--rocket", type=Path, default=DEFAULT_ROCKET, help="rocket description TOML")
    build.add_argument(
        "--out-dir", type=Path, default=None, help="aircraft directory to write (default: beside the TOML)"
    )
    build.add_argument("--check", action="store_true", help="only report whether the files are in sync")
    return parser


def launch_day(args, pad_elevation_m: float):
    """The flight's Atmosphere: the options given, the rest from the campaign's mean launch day
    (sim.dispersions, DispersionConfig.mean_day), or ISA at the pad with --isa."""
    from sim.atmosphere import Atmosphere
    from sim.dispersions import day_atmosphere, load_dispersions

    if args.isa:
        base = Atmosphere.isa(pad_elevation_m)
    else:
        temperature, anomaly, lapse = load_dispersions().mean_day()
        base = day_atmosphere(temperature, anomaly, lapse, pad_elevation_m)
    return Atmosphere(
        ground_temperature_k=base.ground_temperature_k if args.ground_temperature is None else args.ground_temperature,
        ground_pressure_pa=base.ground_pressure_pa if args.ground_pressure is None else args.ground_pressure,
        lapse_rate_k_per_m=base.lapse_rate_k_per_m if args.lapse_rate is None else args.lapse_rate,
        pad_elevation_m=pad_elevation_m,
    )


def _altimeter_product(text: str | None):
    """--altimeter: a product by name or file (relative to the working directory), or None."""
    from sim.altimeter_products import load_product, product_path

    if text is None:
        return None
    path = product_path(text, Path.cwd())
    if not path.is_file():
        raise TellsimError(f"official altimeter product file not found: {path}")
    return load_product(path.resolve())


def _truth_brake_policy(args, rocket):
    """--brakes X (held from burnout) or --brakes-schedule CSV (replayed), truth mode only."""
    from sim.truth import brakes_from_burnout, load_brake_schedule

    given = [
        flag
        for flag, value in (("--brakes", args.brakes), ("--brakes-schedule", args.brakes_schedule))
        if value is not None
    ]
    if not given:
        return None
    if len(given) > 1:
        raise TellsimError("give --brakes or --brakes-schedule, not both")
    if args.mode != "truth":
        raise TellsimError(f"{given[0]} commands the brakes in --mode truth; the other modes have a controller")
    if not rocket.has_airbrakes:
        raise TellsimError(f"{rocket.source} has no [airbrakes]: {given[0]} has nothing to open")
    if args.brakes is not None:
        return brakes_from_burnout(args.brakes)
    return load_brake_schedule(args.brakes_schedule).policy()


def _fly(args) -> int:
    from sim.flight_summary import truth_summary
    from sim.model_files import model_files
    from sim.official_altimeter import official_reading
    from sim.results import (
        FLY_RESULT_NAMES,
        TasksInChildren,
        csv_in_parts,
        side_by_side,
        staged_output,
        write_columns_csv,
        write_json,
    )
    from sim.rocket import load_rocket
    from sim.scenario import truth_scenario
    from sim.truth import fly_truth
    from sim.wind import Wind

    rocket = load_rocket(args.rocket)
    _note_clipped_thrust(rocket)
    wind = Wind(
        speed_mps=args.wind_speed,
        from_deg=args.wind_from,
        reference_height_m=args.wind_reference_height,
        profile_exponent=args.wind_exponent,
        turbulence_severity=args.turbulence,
    )
    atmosphere = launch_day(args, rocket.launch.elevation_m)
    args.altimeter_product = _altimeter_product(args.altimeter)
    args.transients = None if args.ejection_transients is None else args.ejection_transients == "on"
    scenario = truth_scenario(
        rocket,
        wind=wind,
        atmosphere=atmosphere,
        rail_elevation_deg=args.rail_elevation,
        rail_azimuth_deg=args.rail_azimuth,
        pad_time_s=args.pad_time,
        turbulence_seed=args.seed,
    )
    policy = _truth_brake_policy(args, rocket)
    suite = None
    if args.mode != "truth":
        from sim.sensors.suite import DEFAULT_SUITE, load_suite, with_faults

        suite = load_suite(args.sensors or DEFAULT_SUITE, truth_rate_hz=1.0 / scenario.dt_s)
        suite = with_faults(suite, _command_line_faults(args))
    elif args.sensors is not None or args.fault or args.fail or args.estimator or args.estimator_config:
        raise TellsimError("--sensors, --fault, --fail and --estimator need a mode with sensors (not truth)")
    estimator_config = None
    if args.mode in ("closed", "oracle") or args.estimator or args.estimator_config:
        from sim.flight_computer import estimator_configuration, site_lapse_rate_k_per_m

        estimator_config = estimator_configuration(
            args.estimator, args.estimator_config, rocket.launch.elevation_m, site_lapse_rate_k_per_m(isa=args.isa)
        )
    if estimator_config is not None and suite is not None:
        from sim.flight_computer import check_flight_computer

        check_flight_computer(estimator_config, suite)
    if args.mavlink:
        from sim.telemetry.link import check_connection

        check_connection(args.mavlink)
    if args.tlog is not None:
        _check_output_file(args.tlog, "--tlog")
    args.signing = _signing_key(args)
    if args.flight_code is not None:
        from sim.cli_flight_code import fly_with_flight_code

        return fly_with_flight_code(args, rocket, scenario, suite)
    if args.mode in ("closed", "oracle"):
        if not rocket.has_airbrakes:
            raise TellsimError(
                f"{rocket.source} has no [airbrakes]: a closed loop has nothing to control; "
                "fly it with --mode truth or --mode open"
            )
        return _fly_closed(args, rocket, scenario, suite, estimator_config)
    if args.mavlink or args.tlog:
        raise TellsimError("--mavlink and --tlog stream closed or oracle flights")
    if args.drag_scale != 1.0 or args.impulse_scale != 1.0:
        raise TellsimError("--drag-scale and --impulse-scale are model mismatch for --mode closed or oracle")

    started = time.perf_counter()
    with model_files(rocket) as files:
        if files.stale:
            print(
                f"note: JSBSim files beside {rocket.source} are out of date ({', '.join(files.stale)}); "
                "flying a fresh build. Run 'tellsim build' to update them."
            )
        record = fly_truth(files.jsbsim_root, files.model_name, scenario, policy)
    official = official_reading(record, rocket, atmosphere, args.seed, args.altimeter_product, args.transients)
    descent = recovery = None
    if rocket.recovery is not None:  # an ideal altimeter fires the charges in these modes
        from types import SimpleNamespace

        from airbrake.model import normal_gravity
        from sim.recovery import fly_recovery

        descent, recovery = fly_recovery(
            SimpleNamespace(record=record, estimate=None, air=None),
            rocket,
            scenario,
            normal_gravity(rocket.launch.latitude_deg, rocket.launch.elevation_m),
            not args.fail_drogue,
        )
    samples, faults = {}, {}
    if suite is not None:
        from sim.sensors.sampling import realised_faults, sample_suite

        samples = sample_suite(suite, record, args.seed)
        end_s = float(record.columns["time_s"][-1])
        faults = {sid: [f for f in fs if f.start_s <= end_s] for sid, fs in realised_faults(suite, args.seed).items()}
        faults = {sid: fs for sid, fs in faults.items() if fs}  # only the faults that happened
    estimate = None
    if estimator_config is not None:
        from sim.estimation import estimate_metrics, flops_per_step, run_estimator

        estimate = run_estimator(estimator_config, suite, samples, record)
        metrics = estimate_metrics(estimate, record)
        metrics["flops_per_step"], metrics["flops_max_per_step"] = flops_per_step(
            estimator_config, suite, samples, record
        )
    wall_s = time.perf_counter() - started

    summary = truth_summary(record, rocket, official, args.scoring)
    if recovery is not None:
        summary["recovery"] = recovery
        summary["points_counted"] = summary["points"] if recovery["recovered"] else 0.0
    summary.update(
        {
            "mode": args.mode,
            "brakes_from_burnout": args.brakes,
            "brake_schedule": None if args.brakes_schedule is None else str(args.brakes_schedule),
            "wind_speed_mps": args.wind_speed,
            "wind_from_deg": args.wind_from,
            "wind_exponent": args.wind_exponent,
            "turbulence_severity": args.turbulence,
            "rail_elevation_deg": scenario.launch.rail_elevation_deg,
            "rail_azimuth_deg": scenario.launch.rail_azimuth_deg,
            "ground_temperature_k": atmosphere.ground_temperature_k,
            "ground_pressure_pa": atmosphere.ground_pressure_pa,
            "lapse_rate_k_per_m": atmosphere.lapse_rate_k_per_m,
            "seed": args.seed,
            "wall_time_s": wall_s,
        }
    )
    if suite is not None:
        summary["sensor_suite"] = str(suite.source)
        summary["sensor_faults"] = {sid: [f.summary() for f in fs] for sid, fs in faults.items()}
    if estimate is not None:
        summary["estimator"] = {
            "name": estimator_config.name,
            "model": estimator_config.model,
            "filter": estimator_config.filter,
            "projection": estimator_config.projection,
            **{k: (v if math.isfinite(v) else None) for k, v in metrics.items()},
            "events": estimate.events,
            "sensors": estimate.health,
        }
    title = (
        f"{rocket.description} - {args.mode}"
        + (f", brakes {args.brakes:g} from burnout" if args.brakes is not None else "")
        + (f", brakes replayed from {args.brakes_schedule.name}" if args.brakes_schedule is not None else "")
        + (f", wind {args.wind_speed:g} m/s from {args.wind_from:g} deg" if args.wind_speed > 0 else "")
    )
    with staged_output(args.out, FLY_RESULT_NAMES) as staging:
        write_json(staging / "summary.json", summary)
        if samples:
            (staging / "sensors").mkdir()

        truth_parts, join_truth_table = csv_in_parts(staging / "truth.csv", record.columns)  # the largest

        def tables() -> None:
            write_columns_csv(staging / "altimeter.csv", official.samples)
            if descent is not None:
                write_columns_csv(staging / "descent.csv", descent.columns)
            for sensor_id, columns in samples.items():
                write_columns_csv(staging / "sensors" / f"{sensor_id}.csv", columns)
            if estimate is not None:
                write_columns_csv(staging / "estimate.csv", estimate.columns)

        figures = []
        writing = TasksInChildren([*truth_parts, tables])  # first: they run while matplotlib imports here
        if not args.no_plots:
            from sim.plots import plot_ground_track, plot_truth_overview  # matplotlib: only to draw

            target = rocket.target_apogee_agl_m
            flight_figures = [
                lambda: plot_truth_overview(record, staging / "flight.png", title, target, official),
                lambda: plot_ground_track(record, staging / "ground_track.png", title, descent),
            ]

            def estimate_figure() -> None:
                from sim.estimate_plots import plot_estimate

                name = estimator_config.name
                plot_estimate(estimate, record, staging / "estimate.png", f"{title} - estimator {name}")

            figures = [*flight_figures, estimate_figure if estimate is not None else None]
            if suite is not None:  # a figure per sensor and the noise spectra, each a task of its own
                figures += _sensor_figures(suite, samples, record, staging / "sensors", args.seed)
        try:
            side_by_side(figures)  # the figures and the tables at once, on several cores
        except BaseException:
            writing.stop()
            raise
        writing.wait()
        join_truth_table()
        written = sorted(p.name + ("/" if p.is_dir() else "") for p in staging.iterdir())

    print(
        f"{rocket.name}: {args.mode} flight"
        + (f", brakes {args.brakes:g} from burnout" if args.brakes is not None else "")
        + (f", brakes replayed from {args.brakes_schedule}" if args.brakes_schedule is not None else "")
    )
    _print_apogee(summary)
    _print_recovery(summary)
    print(f"  rail exit   {summary['rail_exit_speed_mps']:8.1f} m/s at {summary['rail_exit_time_s']:.3f} s")
    print(
        f"  burnout     {summary['burnout_time_s']:8.3f} s at {summary['burnout_altitude_agl_m']:.0f} m, "
        f"max Mach {summary['max_mach']:.3f}"
    )
    for sensor_id, columns in samples.items():
        print(f"  sensor      {sensor_id:8s} {len(columns['time_s']):6d} samples -> sensors/{sensor_id}.csv")
        for f in faults.get(sensor_id, []):
            until = f" until {f.end_s:g} s" if math.isfinite(f.end_s) else ""
            print(f"    fault     {f.kind} from {f.start_s:g} s{until}" + (f", value {f.value:g}" if f.value else ""))
    if estimate is not None:
        m = summary["estimator"]
        print(
            f"  estimator   {estimator_config.name}: altitude error after burnout rms {m['alt_rms_error_m']:.2f} m, "
            f"max {m['alt_max_error_m']:.2f} m; speed rms {m['vel_rms_error_mps']:.2f} m/s; "
            f"{m['flops_per_step']:.0f} flops/step (max {m['flops_max_per_step']})"
        )
    print(f"  wrote       {args.out}/ ({', '.join(written)}) in {wall_s:.2f} s")
    return 0


def _hold_options(args) -> dict:
    """--hold-deadband / --hold-authority as ControllerConfig fields (absent: its defaults)."""
    out = {}
    if getattr(args, "hold_deadband", None) is not None:
        out["hold_deadband_m"] = args.hold_deadband
    if getattr(args, "hold_authority", None) is not None:
        out["hold_authority_m"] = args.hold_authority
    return out


def _fly_closed(args, rocket, scenario, suite, estimator_config) -> int:
    from sim.flight_computer import flight_computer
    from sim.loop import check_controller_rate

    check_controller_rate(args.controller_rate)
    if args.telemetry_rate > args.controller_rate:
        print(
            f"note: --telemetry-rate {args.telemetry_rate:g} Hz is above the controller rate; the loop produces "
            f"one state per controller period, so telemetry goes at {args.controller_rate:g} Hz"
        )
        args.telemetry_rate = args.controller_rate
    setup = flight_computer(
        rocket,
        estimator_config,
        kind=args.controller,
        rate_hz=args.controller_rate,
        delay_s=args.delay,
        mach_limit=args.mach_limit,
        aim=args.scoring,
        **_hold_options(args),
    )
    telemetry = _telemetry(args, rocket)
    try:
        return _fly_closed_flights(args, rocket, scenario, suite, estimator_config, setup, telemetry)
    finally:
        if telemetry:  # the temporary tlog goes, whatever happened
            telemetry["path"].unlink(missing_ok=True)


def _closed_loop_results(args, rocket, scenario, suite, estimator_config, setup, telemetry, on_main_flight):
    """The closed-loop flight and its twins, its telemetry finished; their summary; the wall time."""
    import numpy as np

    from sim.closed_loop import closed_loop_flights, closed_loop_summary

    started = time.perf_counter()
    try:
        results = closed_loop_flights(
            rocket,
            scenario,
            suite,
            args.seed,
            setup,
            args.mode,
            args.impulse_scale,
            args.drag_scale,
            compare=not args.no_compare,
            observer=telemetry["observer"] if telemetry else None,
            altimeter_product=args.altimeter_product,
            ejection_transients=args.transients,
            drogue_works=not args.fail_drogue,
            on_main_flight=on_main_flight,
        )
        if telemetry:
            main_flight = results[args.mode]
            if main_flight.descent is not None:
                telemetry["observer"].descent(main_flight.descent, float(main_flight.record.columns["time_s"][-1]))
            telemetry["observer"].finish(
                main_flight.official,
                float(np.max(main_flight.record.columns["altitude_agl_m"])),
                float(main_flight.record.columns["time_s"][-1]),
            )
    finally:
        if telemetry:
            telemetry["packets"] = telemetry["tlog"].close()
            telemetry["report"] = telemetry["streamer"].close() if telemetry["streamer"] else None
    wall_s = time.perf_counter() - started
    summary = closed_loop_summary(results, rocket, args.mode, args.scoring)
    summary.update(
        {
            "mode": args.mode,
            "controller": args.controller,
            "estimator": estimator_config.name,
            "sensor_suite": str(suite.source),
            "seed": args.seed,
            "wind_speed_mps": args.wind_speed,
            "wind_from_deg": args.wind_from,
            "drag_scale": args.drag_scale,
            "impulse_scale": args.impulse_scale,
            "ground_temperature_k": scenario.atmosphere.ground_temperature_k,
            "ground_pressure_pa": scenario.atmosphere.ground_pressure_pa,
            "lapse_rate_k_per_m": scenario.atmosphere.lapse_rate_k_per_m,
            "flight_precision": precision.requested(),
            "wall_time_s": wall_s,
        }
    )
    return results, summary, wall_s


def _main_flight_tables(main, staging: Path):
    """The tables of the main flight alone (not its twins): tasks to run side by side, and the join
    that puts truth.csv together after them."""
    from sim.results import csv_in_parts, write_columns_csv

    def tables() -> None:
        write_columns_csv(staging / "altimeter.csv", main.official.samples)
        if main.descent is not None:
            write_columns_csv(staging / "descent.csv", main.descent.columns)
        write_columns_csv(staging / "estimate.csv", main.estimate.columns)
        control = {f"{k}" if k != "state" else "state_code": v for k, v in main.control.items()}
        write_columns_csv(staging / "control.csv", control)
        (staging / "sensors").mkdir()
        for sensor_id, columns in main.samples.items():
            write_columns_csv(staging / "sensors" / f"{sensor_id}.csv", columns)

    truth_parts, join_truth_table = csv_in_parts(staging / "truth.csv", main.record.columns)  # the largest
    return [*truth_parts, tables], join_truth_table


def _main_flight_figures(args, rocket, main, staging: Path, title: str) -> list:
    """The figures of the main flight alone, as tasks (importing matplotlib here, 0.5 s)."""
    if args.no_plots:
        return []
    from sim.plots import plot_ground_track, plot_truth_overview  # matplotlib: only to draw

    target = rocket.target_apogee_agl_m
    return [
        lambda: plot_truth_overview(main.record, staging / "flight.png", title, target, main.official),
        lambda: plot_ground_track(main.record, staging / "ground_track.png", title, main.descent),
    ]


def _fly_closed_flights(args, rocket, scenario, suite, estimator_config, setup, telemetry) -> int:
    from sim.results import FLY_RESULT_NAMES, TasksInChildren, side_by_side, staged_output, write_json

    title = f"{rocket.description} - {args.mode}, {args.controller}, estimator {estimator_config.name}" + (
        f", wind {args.wind_speed:g} m/s" if args.wind_speed > 0 else ""
    )
    with staged_output(args.out, FLY_RESULT_NAMES) as staging:
        main_files = []  # the main flight's files and figures, written while its twins fly
        joins = []

        def write_main_flight(main) -> None:
            if telemetry:  # the telemetry's threads are running: fork nothing until they end
                return
            tables, join = _main_flight_tables(main, staging)
            main_files.append(TasksInChildren(tables))  # first: they run while matplotlib imports here
            joins.append(join)
            main_files.append(TasksInChildren(_main_flight_figures(args, rocket, main, staging, title)))

        try:
            results, summary, wall_s = _closed_loop_results(
                args, rocket, scenario, suite, estimator_config, setup, telemetry, write_main_flight
            )
            write_json(staging / "summary.json", summary)
            main = results[args.mode]
            tasks = []  # what is left to write: the figure of all three flights (and, when the main
            # flight's files did not start while the twins flew, those)
            if not args.no_plots:
                from sim.estimate_plots import plot_closed_loop  # matplotlib: only to draw

                target = rocket.target_apogee_agl_m
                tasks = [
                    lambda: plot_closed_loop(
                        results, args.mode, staging / "closed_loop.png", title, target, args.scoring
                    )
                ]
            if not main_files:
                tables, join = _main_flight_tables(main, staging)
                tasks += [*_main_flight_figures(args, rocket, main, staging, title), *tables]
                joins.append(join)
            side_by_side(tasks)
            for running in main_files:
                running.wait()
        except BaseException:
            for running in main_files:
                running.stop()
            raise
        for join in joins:
            join()
        if telemetry and args.mavlink:
            shutil.copyfile(telemetry["path"], staging / "flight.tlog")
        written = sorted(p.name + ("/" if p.is_dir() else "") for p in staging.iterdir())
    if telemetry:
        if args.tlog:
            args.tlog.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(telemetry["path"], args.tlog)
            print(f"  tlog        {telemetry['packets']} packets -> {args.tlog}")
    print(f"{rocket.name}: {args.mode} loop, controller {args.controller}, estimator {estimator_config.name}")
    _print_apogee(summary)
    _print_recovery(summary)
    scale = "official" if args.scoring == "official" else "geometric"
    for name in ("unbraked", "oracle"):
        if f"points_{name}" not in summary:
            continue
        shown = summary[f"apogee_{name}_official_agl_m" if scale == "official" else f"apogee_{name}_agl_m"]
        gain = (
            f"the airbrakes win {summary['points_won_by_airbrakes']:+.1f}"
            if name == "unbraked"
            else f"lost to estimation: {summary['points_lost_to_estimation']:+.2f}"
        )
        print(f"  {name:11s} {shown:8.1f} m {scale}, {summary[f'points_{name}']:.1f} points ({gain})")
    servo = (
        f"; peak hinge moment {summary['brake_peak_hinge_moment_nm']:.2f} N m "
        f"({100 * summary['brake_peak_hinge_to_stall']:.0f} % of stall), stalled {summary['brake_stalled_s']:.2f} s"
        if "brake_peak_hinge_moment_nm" in summary
        else ""
    )
    print(
        f"  brakes      {summary['brake_travel_strokes']:8.2f} strokes of travel, {summary['brake_reversals']} "
        f"reversals, {summary['brake_time_at_rate_limit_s']:.2f} s at the rate limit{servo}"
    )
    metrics = summary.get("estimator_metrics", {})
    if metrics:
        print(
            f"  estimator   altitude error after burnout rms {metrics['alt_rms_error_m']:.2f} m, "
            f"max {metrics['alt_max_error_m']:.2f} m"
        )
    print(f"  wrote       {args.out}/ ({', '.join(written)}) in {wall_s:.1f} s")
    if telemetry and telemetry["report"] is not None:
        report = telemetry["report"]
        if not report.connected:
            print(f"  mavlink     not connected ({report.error}); the flight and flight.tlog are unaffected")
        else:
            print(
                f"  mavlink     streamed live to {args.mavlink}: sent {report.sent}, failed {report.failed}, "
                f"answered {report.answered} requests"
            )
    return 0


def _print_recovery(summary: dict) -> None:
    r = summary.get("recovery")
    if not r:
        return
    verdict = (
        "recovered"
        if r["recovered"]
        else f"NOT recovered: {r['recovery_problems']}; the {summary['points']:.1f} points do not count"
    )
    print(
        f"  recovery    drogue at {r['drogue_fire_s']:.2f} s ({r['drogue_fired_by']}, "
        f"{r['drogue_after_apogee_s']:+.2f} s "
        f"after apogee, {r['drogue_opening_speed_mps']:.0f} m/s), main at {r['main_fire_height_agl_m']:.0f} m "
        f"({r['main_fired_by']}); landed {r['drift_m']:.0f} m from the pad after {r['descent_time_s']:.0f} s: {verdict}"
    )


def _check_output_file(path: Path, option: str) -> None:
    """A file the run will write: not a directory, a name the file system takes, a parent that exists
    or can be made. Checked before flying, so a bad name fails before anything is written."""
    if path.is_dir():
        raise TellsimError(f"{option} {path} is a directory; give a file name")
    parent = path.parent if str(path.parent) else Path(".")
    try:
        limit = os.pathconf(parent if parent.exists() else ".", "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    if len(path.name.encode()) > limit:
        raise TellsimError(f"{option}: the file name is {len(path.name.encode())} bytes, the file system takes {limit}")
    if parent.exists() and not parent.is_dir():
        raise TellsimError(f"{option} {path}: {parent} is not a directory")


def _print_apogee(summary: dict) -> None:
    """Both apogees, which one is scored, and the points (and a note when JSBSim was stepped from
    Python: the same flight at about twice the cost)."""
    if summary.get("jsbsim_stepping", "compiled") != "compiled":
        print(
            f"note: JSBSim stepped from Python ({summary['jsbsim_stepping'].removeprefix('python: ')}); "
            "the flight is the same, at about twice the cost"
        )
    official, geometric = summary["apogee_official_agl_m"], summary["apogee_agl_m"]
    print(
        f"  apogee      {official:8.1f} m on the official altimeter ({summary['official_altimeter']['product']}), "
        f"{geometric:.1f} m geometric at {summary['apogee_time_s']:.2f} s "
        f"(official - geometric {official - geometric:+.1f} m, {100 * (official / geometric - 1):+.2f} %)"
    )
    print(
        f"  points      {summary['points']:8.1f} of 350, scored on the {summary['scoring']} apogee "
        f"(target {summary['target_agl_m']:.0f} m, error {summary['apogee_error_m']:+.1f} m)"
    )


def _telemetry(args, rocket) -> dict | None:
    """Live telemetry for the main flight: a tlog written packet by packet (to a temporary file,
    copied into place when the run succeeds) and, with --mavlink, a paced stream."""
    if not (args.mavlink or args.tlog):
        return None
    import tempfile

    from sim.telemetry.link import Streamer
    from sim.telemetry.live import LiveTelemetry, TlogSink

    handle, name = tempfile.mkstemp(prefix="tellsim-", suffix=".tlog")
    os.close(handle)
    tlog = TlogSink(name, args.system_id, signing_key=args.signing)
    streamer = None
    if args.mavlink:
        pace = "unpaced" if args.speed is None else f"at {args.speed:g}x real time"
        print(f"  mavlink     streaming to {args.mavlink} {pace} while the flight is simulated", flush=True)
        streamer = Streamer(
            args.mavlink, args.speed, args.system_id, signing_key=args.signing, first_time_s=-args.pad_time
        )
    sinks = [tlog] + ([streamer] if streamer else [])
    from sim.telemetry.messages import TelemetryRates

    observer = LiveTelemetry(
        sinks,
        rocket.launch.latitude_deg,
        rocket.launch.longitude_deg,
        rocket.launch.elevation_m,
        TelemetryRates(args.telemetry_rate),
    )
    return {"observer": observer, "tlog": tlog, "streamer": streamer, "path": Path(name)}


def _command_line_faults(args) -> list:
    from sim.sensors.faults import parse_fault

    faults = [parse_fault(text) for text in args.fault]
    for text in args.fail:
        sensor, _, time_s = text.partition("@")
        if not sensor or not time_s:
            raise TellsimError(f"--fail {text!r}: expected SENSOR@TIME_S, e.g. baro1@5")
        faults.append(parse_fault(f"{sensor}:dropout@{time_s}"))
    return faults


def _sensor_figures(suite, samples, record, directory: Path, seed: int) -> list:
    """Tasks drawing each sensor's figure and the noise spectra (sim.sensors.plots, with scipy.signal,
    imported here: once, not in each task's child)."""
    import numpy as np

    from sim.sensors.plots import plot_noise_psd, plot_sensor

    def sensor_figure(sensor):
        return lambda: plot_sensor(sensor, samples[sensor.spec.id], record, directory / f"{sensor.spec.id}.png")

    def noise_figure() -> None:
        plot_noise_psd(suite, directory / "noise_psd.png", np.random.default_rng(seed))

    return [noise_figure, *(sensor_figure(sensor) for sensor in suite.sensors)]


def _signing_key(args) -> bytes | None:
    from sim.telemetry.signing import key_from_file, key_from_passphrase

    if args.signing_key is not None and args.signing_passphrase is not None:
        raise TellsimError("give --signing-key or --signing-passphrase, not both")
    if args.signing_key is not None:
        return key_from_file(args.signing_key)
    if args.signing_passphrase is not None:
        return key_from_passphrase(args.signing_passphrase)
    return None


def _replay(args) -> int:
    from sim.telemetry.link import check_connection, stream
    from sim.telemetry.tlog import read_tlog

    check_connection(args.mavlink)
    packets = read_tlog(args.tlog)
    if not packets:
        raise TellsimError(f"{args.tlog}: no MAVLink packets")
    system = packets[0][1].get_srcSystem()
    report = stream(packets, args.mavlink, args.speed, system_id=system, component_id=packets[0][1].get_srcComponent())
    if not report.connected:
        raise TellsimError(f"cannot open {args.mavlink}: {report.error}")
    print(f"replayed {report.sent} of {len(packets)} packets from {args.tlog} to {args.mavlink}")
    return 0


def _note_clipped_thrust(rocket) -> None:
    from sim.motor import NEGATIVE_NOISE_FRACTION

    curve = rocket.motor.curve
    if curve.clipped_points:
        print(
            f"note: {curve.clipped_points} slightly negative thrust point(s) of {curve.source} set to zero "
            f"(logging noise, within {100 * NEGATIVE_NOISE_FRACTION:g} % of the peak)"
        )


def _build(args) -> int:
    from sim.jsbsim_build import stale_files, write_files
    from sim.rocket import load_rocket

    rocket = load_rocket(args.rocket)
    _note_clipped_thrust(rocket)
    target = args.out_dir if args.out_dir is not None else rocket.source.parent
    if args.check:
        stale = stale_files(rocket, target)
        if stale:
            print(f"out of date in {target}: {', '.join(stale)} (run 'tellsim build')")
            return 1
        print(f"{target}: JSBSim files in sync with {rocket.source.name}")
        return 0
    for path in write_files(rocket, target):
        print(f"wrote {path}")
    return 0


def _fit_noise(args) -> int:
    from sim.sensors.fit_noise import fit_log, noise_models_toml, read_log

    fitted = fit_log(read_log(args.log_dir, args.log_format), args.max_order)
    if not fitted:
        raise TellsimError(f"{args.log_dir}: no phase long enough to fit")
    args.out.write_text(noise_models_toml(fitted, args.source or str(args.log_dir), args.log_dir, args.log_format))
    for f in fitted:
        print(f"  {f.channel:14s} {f.phase:6s} AR({f.model.order:2d})  std {f.residual_std:.4g}  ({f.samples} samples)")
    print(f"wrote {args.out}")
    return 0


FLY_DEFAULTS = Path(__file__).resolve().parent / "configs" / "fly.toml"
REPO_ROOT = Path(__file__).resolve().parent.parent
_NOT_CONFIG = {"config", "print_config", "command", "signing_passphrase"}  # no secrets in printed configs


def _fly_config_layer(fly, path: Path, relative_to: Path, other_tables: tuple[str, ...] = ()) -> dict:
    """The [fly] table of a run configuration, checked against the options and their types
    (`other_tables`: tables another command reads from the same file, e.g. compare-log's [log])."""
    from sim.config_reader import read_toml

    data = read_toml(path)
    unknown_tables = set(data) - {"fly", *other_tables}
    if unknown_tables:
        raise TellsimError(f"{path}: unknown table [{sorted(unknown_tables)[0]}] (a run configuration has [fly])")
    table = data.get("fly", {})
    actions = {a.dest: a for a in fly._actions if a.dest not in _NOT_CONFIG and a.dest != "help"}
    out = {}
    for key, value in table.items():
        action = actions.get(key)
        if action is None:
            close = [k for k in actions if k.replace("_", "") == key.replace("_", "").replace("-", "")]
            raise TellsimError(f"{path}: fly.{key}: unknown key" + (f" (did you mean {close[0]}?)" if close else ""))
        if isinstance(action, argparse._StoreTrueAction):
            if not isinstance(value, bool):
                raise TellsimError(f"{path}: fly.{key} must be true or false")
            out[key] = value
            continue
        if isinstance(action, argparse._AppendAction):
            items = value if isinstance(value, list) else [value]
            out[key] = [str(v) for v in items]
            continue
        try:
            converted = action.type(str(value)) if action.type is not None else value
        except (argparse.ArgumentTypeError, ValueError) as exc:
            raise TellsimError(f"{path}: fly.{key}: {exc}") from None
        if action.choices is not None and converted not in action.choices:
            raise TellsimError(f"{path}: fly.{key} must be one of {', '.join(map(str, action.choices))}")
        if (action.type is Path or isinstance(converted, Path)) and key != "out":
            # input files: relative to where the configuration lives; the output: to where you run
            converted = Path(converted) if Path(converted).is_absolute() else relative_to / converted
        out[key] = converted
    return out


def _print_config(args) -> None:
    from estimator.presets import DEFAULT_ESTIMATOR
    from sim.sensors.suite import DEFAULT_SUITE

    effective = dict(vars(args))
    if args.mode != "truth":
        effective["sensors"] = effective.get("sensors") or DEFAULT_SUITE
        if args.mode != "open" and not effective.get("estimator"):
            effective["estimator"] = DEFAULT_ESTIMATOR
    lines = ["# tellsim fly: effective configuration (fly it again with --config THIS_FILE)", "[fly]"]
    for key, value in sorted(effective.items()):
        if key in _NOT_CONFIG or value is None or value == []:
            continue
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, (int, float)):
            text = repr(value)
        elif isinstance(value, list):
            text = "[" + ", ".join(f'"{v}"' for v in value) + "]"
        else:
            text = '"' + str(value).replace("\\", "/") + '"'
        lines.append(f"{key} = {text}")
    print("\n".join(lines))


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _terminate(signum, frame) -> None:
    """SIGTERM unwinds like Ctrl-C: staging directories and temporary files are removed."""
    raise KeyboardInterrupt


def _interrupt_again(unraisable) -> None:
    """sys.unraisablehook: a KeyboardInterrupt (Ctrl-C, or SIGTERM through _terminate) that lands
    while Python runs a callback from C (llvmlite's object cache, while numba loads or compiles a
    kernel) cannot unwind through the C frames. Python would print it as "Exception ignored ...
    Traceback" and carry on flying. It is delivered again instead, 10 ms later from a timer thread
    (_thread.interrupt_main: here, inside the hook, it would land in the hook itself), and lands
    in Python's own code (or, inside another callback, comes back here)."""
    if isinstance(unraisable.exc_value, KeyboardInterrupt):
        import _thread
        import signal
        import threading

        # as the signal whose Python handler raises KeyboardInterrupt: SIGTERM's (_terminate),
        # SIGINT's when SIGTERM has another one (a process started with SIGINT ignored, as
        # background jobs are, would not get an interrupt_main of SIGINT at all)
        again = signal.SIGTERM if signal.getsignal(signal.SIGTERM) is _terminate else signal.SIGINT
        threading.Timer(0.01, _thread.interrupt_main, (again,)).start()
        return
    sys.__unraisablehook__(unraisable)


def install_interrupt_handling() -> None:
    """SIGTERM as Ctrl-C (unless someone set a handler), and an interrupt inside a C callback
    delivered again (_interrupt_again)."""
    import signal

    if signal.getsignal(signal.SIGTERM) in (signal.SIG_DFL, None):
        signal.signal(signal.SIGTERM, _terminate)
    if sys.unraisablehook is sys.__unraisablehook__:
        sys.unraisablehook = _interrupt_again


def main(argv: list[str] | None = None) -> int:
    install_interrupt_handling()
    parser = _parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["fly"]:
        try:
            parser.fly_parser.set_defaults(**_fly_config_layer(parser.fly_parser, FLY_DEFAULTS, REPO_ROOT))
            pre, _ = parser.parse_known_args(argv)
            if pre.config is not None:
                if not pre.config.is_file():
                    raise TellsimError(f"run configuration not found: {pre.config}")
                layer = _fly_config_layer(parser.fly_parser, pre.config, pre.config.resolve().parent)
                parser.fly_parser.set_defaults(**layer)
        except TellsimError as exc:
            print(f"tellsim: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    args = parser.parse_args(argv)
    if getattr(args, "flight_precision", None):  # before the flight code loads (estimator.c_library)
        os.environ[precision.VARIABLE] = args.flight_precision
    if getattr(args, "print_config", False):
        _print_config(args)
        return 0
    try:
        # a precision nobody builds is refused before anything is built for it: its kernels'
        # directory is not one the other processes keep (estimator.numba_cache.configure)
        precision.check(precision.requested())
        if args.command == "fly":
            from sim import results

            results.CSV_DIGITS = args.csv_digits
            return _fly(args)
        if args.command == "build":
            return _build(args)
        if args.command in ("rocket", "import-ork"):
            from sim import cli_rocket

            return cli_rocket.run_rocket(args) if args.command == "rocket" else cli_rocket.run_import_ork(args)
        if args.command == "target-bench":
            from sim import cli_target_bench

            return cli_target_bench.run_target_bench(args)
        if args.command == "compare-log":
            from sim import cli_compare

            return cli_compare.run_compare_log(args)
        if args.command == "fit-noise":
            return _fit_noise(args)
        if args.command == "replay":
            return _replay(args)
        if args.command in ("score", "tune"):
            from sim import cli_campaign

            return cli_campaign.run_score(args) if args.command == "score" else cli_campaign.run_tune(args)
        if args.command in ("estimators", "q-schedule", "estimate-log"):
            from sim import cli_estimators

            return {
                "estimators": cli_estimators.run_estimators,
                "q-schedule": cli_estimators.run_q_schedule,
                "estimate-log": cli_estimators.run_estimate_log,
            }[args.command](args)
    except (TellsimError, FlightCodeBuildError) as exc:
        sys.stderr.write(f"tellsim: error: {_one_line(str(exc))}\n")
        return EXIT_BAD_INPUT
    except OSError as exc:  # a full disk, a name too long, a path that cannot be written
        where = f": {exc.filename}" if getattr(exc, "filename", None) else ""
        sys.stderr.write(f"tellsim: error: {_one_line(exc.strerror or str(exc))}{where}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write("tellsim: interrupted\n")
        return 130
    raise AssertionError(f"unhandled command {args.command}")


QUICK_EXIT_COMMANDS = ("fly",)  # commands that start no worker processes, pools or clusters


def run() -> None:
    """The `tellsim` command: main(), then, after a `fly`, leave without the interpreter's teardown.
    A closed-loop fly ends with about 180,000 live objects (numba's and matplotlib's registries
    among them); Python frees them one by one at exit, 0.15-0.35 s of a 3 s command. By then
    every file is written and closed (each in a `with` block, the output directory renamed into
    place), so after flushing stdout and stderr the process ends at once (os._exit). Commands
    that run worker pools, a Dask cluster or MAVProxy end the normal way, their atexit handlers
    and finalizers run; so does a run under a profiler or a tracer (`python -m cProfile -m sim.cli
    fly`, coverage), which writes its results at exit."""
    argv = sys.argv[1:]
    code = main(argv)
    watched = sys.getprofile() is not None or sys.gettrace() is not None
    if argv[:1] and argv[0] in QUICK_EXIT_COMMANDS and not watched:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a reader that went away, a stream already closed
                pass
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    run()
