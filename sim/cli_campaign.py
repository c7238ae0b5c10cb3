"""`tellsim score`: a dispersed campaign (or several, on common random numbers) and its report."""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from estimator import precision
from sim.errors import TellsimError

if TYPE_CHECKING:
    import numpy as np

DEFAULT_WORKERS = os.cpu_count() or 1  # flights are independent: a process pool by default


def add_commands(sub, helpers) -> None:
    sc = sub.add_parser("score", help="fly a dispersed campaign and report the points")
    sc.add_argument("--runs", type=helpers["positive_int"], default=200, help="flights (default 200)")
    sc.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT", help="an existing Dask scheduler")
    sc.add_argument("--dask-local", action="store_true", help="start a Dask LocalCluster with --workers processes")
    sc.add_argument("--out", type=Path, default=Path("runs/campaign"), help="output directory")
    sc.add_argument("--resume", action="store_true", help="keep DIR/flights.csv and fly only the missing flights")
    sc.add_argument(
        "--mode",
        choices=("closed", "truth"),
        default="closed",
        help="closed (default) or truth: dispersed flights with the brakes stowed",
    )
    sc.add_argument("--no-oracle", action="store_true", help="skip the oracle twin of each flight (half the cost)")
    _add_campaign_arguments(sc, helpers)
    sc.add_argument(
        "--compare",
        nargs="+",
        type=Path,
        default=None,
        metavar="CONFIG.toml",
        help="fly each configuration ([fly] keys: estimator, estimator_config, controller, "
        "controller_rate, mach_limit, sensors) on the same flights; paired differences",
    )
    sc.add_argument("--no-plots", action="store_true")
    from sim.cli_flight_code import add_arguments as add_flight_code_arguments

    add_flight_code_arguments(sc)


def add_tune_command(sub, helpers) -> None:
    tn = sub.add_parser("tune", help="co-tune estimator noise and controller for mean points (held-out check)")
    from sim.cli_flight_code import add_precision_argument

    add_precision_argument(tn)
    tn.add_argument("--train", type=helpers["positive_int"], default=100, help="training flights (default 100)")
    tn.add_argument("--holdout", type=helpers["positive_int"], default=100, help="held-out flights (default 100)")
    tn.add_argument("--max-evaluations", type=helpers["positive_int"], default=30)
    tn.add_argument(
        "--quantile",
        type=helpers["percentile"],
        default=None,
        help="maximise this percentile (0-100) instead of the mean",
    )
    tn.add_argument(
        "--travel-weight",
        type=helpers["non_negative"],
        default=0.0,
        metavar="POINTS_PER_STROKE",
        help="subtract this many points per stroke of mean airbrake travel (the servo's wear; default 0)",
    )
    tn.add_argument("--out", type=Path, default=Path("runs/tune"))
    _add_campaign_arguments(tn, helpers)
    from sim.cli_flight_code import add_code_arguments

    add_code_arguments(tn)
    tn.add_argument(
        "--tune-param",
        action="append",
        default=[],
        metavar="NAME=LOW:HIGH[:START]",
        help="with --flight-code: tune this number of the library's config text (KEY=VALUE words) "
        "within LOW..HIGH from START (default the middle); repeatable",
    )


def _add_campaign_arguments(parser, helpers) -> None:
    """What score and tune share: the executor, the seed, the dispersions and the flight computer."""
    parser.add_argument(
        "--workers",
        type=helpers["positive_int"],
        default=DEFAULT_WORKERS,
        help=f"local processes (default: one per core, {DEFAULT_WORKERS} here)",
    )
    parser.add_argument("--seed", type=helpers["seed"], default=1, help="campaign seed (default 1)")
    parser.add_argument(
        "--dispersions",
        type=Path,
        default=None,
        metavar="FILE",
        help="dispersion TOML (default sim/configs/dispersions.toml)",
    )
    parser.add_argument("--rocket", type=Path, default=None)
    parser.add_argument("--sensors", type=Path, default=None)
    parser.add_argument("--estimator", default="ekf")
    parser.add_argument("--estimator-config", type=Path, default=None)
    parser.add_argument("--controller", choices=("predictive", "pid", "bang_bang"), default="predictive")
    parser.add_argument(
        "--controller-rate",
        type=helpers["positive_float"],
        default=100.0,
        metavar="HZ",
        help="controller rate: 1000 Hz / a whole number (default 100)",
    )
    parser.add_argument("--mach-limit", type=helpers["positive_float"], default=0.8, metavar="M")
    parser.add_argument(
        "--hold-deadband",
        type=helpers["non_negative"],
        default=None,
        metavar="M",
        help="predictive: hold the brakes within M of the target (default: the controller's)",
    )
    parser.add_argument(
        "--hold-authority",
        type=helpers["non_negative"],
        default=None,
        metavar="M",
        help="predictive: hold the brakes while their authority is under M",
    )
    parser.add_argument(
        "--scoring",
        choices=("official", "geometric"),
        default="official",
        help="score the official COTS altimeter's reading (default), or the geometric apogee as "
        "before; the flight computer aims at the same scale",
    )
    parser.add_argument(
        "--altimeter",
        default=None,
        metavar="PRODUCT",
        help="official altimeter: rrc3, altos or a product .toml (default: the rocket file's)",
    )
    parser.add_argument(
        "--ejection-transients",
        choices=("on", "off"),
        default=None,
        help="record the ejection's bay pressure transients on the official altimeter (default: "
        "the rocket file's, off for Tell)",
    )


def run_tune(args) -> int:
    from sim.tuning import estimator_config_text, run_config_text, tune

    args.mode, args.no_oracle = "closed", True
    if args.tune_param and args.flight_code is None:
        raise TellsimError("--tune-param tunes a flight code's config: give --flight-code LIB.so|SRC.c")
    if args.flight_code is not None:
        return _run_tune_flight_code(args)
    spec = _spec(args, "tune")
    train, holdout = _tune_sets(args)
    print(f"tuning {spec.estimator} + {spec.controller} on {args.train} flights, held out {args.holdout}")
    result = tune(
        spec,
        train,
        holdout,
        args.out / "work",
        args.workers,
        args.max_evaluations,
        args.quantile,
        _tune_progress,
        args.travel_weight,
    )
    estimator_file = args.out / "estimator_tuned.toml"
    estimator_file.write_text(estimator_config_text(spec.estimator, result.parameters))
    (args.out / "tuned.toml").write_text(run_config_text(spec, estimator_file, result.parameters))
    _tune_report(
        args,
        f"Co-tuning: {spec.estimator} + {spec.controller}",
        result,
        f"the C flight code in {precision.requested()} precision",
        "Parameters: " + ", ".join(f"{k} = {v:.4g}" for k, v in result.parameters.items()),
        "estimator_tuned.toml, ",
    )
    return 0


def _tune_sets(args) -> tuple[list[int], list[int]]:
    """The training and held-out flight indices; the output directory made."""
    args.out.mkdir(parents=True, exist_ok=True)
    return list(range(args.train)), list(range(args.train, args.train + args.holdout))


def _tune_progress(n, values, score) -> None:
    shown = ", ".join(f"{k} {v:.4g}" for k, v in values.items())
    print(f"  evaluation {n:3d}: {score:7.2f} points  ({shown})", flush=True)


def _tune_report(args, title: str, result, setting: str, parameters_line: str, also_written: str) -> None:
    """tune_report.md (the objective, the flights, default against tuned on each set) and the console's
    table."""
    what = f"{args.quantile:g}th percentile" if args.quantile is not None else "mean"
    if args.travel_weight:
        what += f" less {args.travel_weight:g} per stroke of mean airbrake travel"
    report = [
        f"# {title}, {what} points",
        "",
        f"{args.train} training flights (indices 0-{args.train - 1}), {args.holdout} held out, seed {args.seed}, "
        f"{result.evaluations} evaluations; {setting}.",
        "",
        "| set | default | tuned |",
        "|---|---|---|",
        f"| training | {result.train_default:.2f} | {result.train_tuned:.2f} |",
        f"| held out | {result.holdout_default:.2f} | {result.holdout_tuned:.2f} |",
        "",
        parameters_line,
        "",
    ]
    (args.out / "tune_report.md").write_text("\n".join(report))
    print("\n".join(report[4:10]))
    print(f"  -> {args.out}/tuned.toml (fly with --config), {also_written}tune_report.md")


def _run_tune_flight_code(args) -> int:
    """`tune --flight-code LIB --tune-param NAME=LOW:HIGH`: a team's config numbers for points."""
    from sim.tuning import config_with, parse_config_parameters, tune_flight_code

    if not args.tune_param:
        raise TellsimError("tune --flight-code: name what to tune with --tune-param NAME=LOW:HIGH[:START]")
    parameters = parse_config_parameters(args.tune_param)
    spec = _spec(args, "tune")
    train, holdout = _tune_sets(args)
    label = spec.flight_code_source or spec.flight_code
    print(
        f"tuning {Path(label).name} ({', '.join(p.name for p in parameters)}) on {args.train} flights, "
        f"held out {args.holdout}"
    )
    result = tune_flight_code(
        spec,
        parameters,
        train,
        holdout,
        args.workers,
        args.max_evaluations,
        args.quantile,
        _tune_progress,
        args.travel_weight,
    )
    tuned_config = config_with(spec.flight_code_config, result.parameters)
    default_config = config_with(spec.flight_code_config, {p.name: p.start for p in parameters})
    (args.out / "tuned.toml").write_text(
        "# tuned by `tellsim tune --flight-code`: fly it with `tellsim fly --config THIS_FILE`\n[fly]\n"
        f"flight_code = {_toml_string(label)}\nflight_code_config = {_toml_string(tuned_config)}\n"
        + (
            f"flight_code_define = [{', '.join(map(_toml_string, args.flight_code_define))}]\n"
            if args.flight_code_define
            else ""
        )
    )
    _tune_report(
        args,
        f"Tuning a flight code's config: {Path(label).name}",
        result,
        "the library's config text, KEY=VALUE words",
        f"Default config: `{default_config}`; tuned: `{tuned_config}`",
        "",
    )
    return 0


def _toml_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _spec(args, label="default", overrides=None):
    from airbrake.controllers import ControllerConfig
    from sim.campaign import CampaignSpec
    from sim.dispersions import load_dispersions
    from sim.model_files import DEFAULT_ROCKET
    from sim.sensors.suite import DEFAULT_SUITE

    o = overrides or {}
    for path in (args.rocket, o.get("sensors") or args.sensors, o.get("estimator_config") or args.estimator_config):
        if path is not None and not Path(path).is_file():
            raise TellsimError(f"file not found: {path}")
    spec = CampaignSpec(
        rocket_path=str(Path(args.rocket or DEFAULT_ROCKET).resolve()),
        suite_path=str(Path(o.get("sensors") or args.sensors or DEFAULT_SUITE).resolve()),
        estimator=o.get("estimator", args.estimator),
        estimator_config_path=str(Path(o["estimator_config"]).resolve())
        if o.get("estimator_config")
        else (str(args.estimator_config.resolve()) if args.estimator_config else None),
        controller=o.get("controller", args.controller),
        controller_rate_hz=float(o.get("controller_rate", args.controller_rate)),
        mach_limit=float(o.get("mach_limit", args.mach_limit)),
        dispersions=load_dispersions(args.dispersions),
        seed=args.seed,
        mode=args.mode,
        with_oracle=not args.no_oracle and getattr(args, "flight_code", None) is None,
        label=label,
        scoring=args.scoring,
        altimeter=_altimeter_path(args.altimeter),
        hold_deadband_m=float(
            o.get(
                "hold_deadband",
                args.hold_deadband if args.hold_deadband is not None else ControllerConfig.hold_deadband_m,
            )
        ),
        hold_authority_m=float(
            o.get(
                "hold_authority",
                args.hold_authority if args.hold_authority is not None else ControllerConfig.hold_authority_m,
            )
        ),
        ejection_transients=None if args.ejection_transients is None else args.ejection_transients == "on",
        **_flight_code_fields(args),
    )
    _check_spec(spec)
    return spec


def _flight_code_fields(args) -> dict:
    """--flight-code for a campaign: built once here (a .c file), flown by path in every worker."""
    if getattr(args, "flight_code", None) is None:
        return {}
    from sim.flight_code import flight_code_from

    if args.mode != "closed":
        raise TellsimError("--flight-code flies closed-loop campaigns (--mode closed)")
    code = flight_code_from(
        args.flight_code, args.flight_code_config, args.flight_code_timeout, tuple(args.flight_code_define)
    )
    return {
        "flight_code": str(code.library),
        "flight_code_config": code.config,
        "flight_code_timeout_s": code.timeout_s,
        "flight_code_source": str(code.source) if code.source is not None else None,
    }


def _altimeter_path(text: str | None) -> str | None:
    """A product name or file given on the command line, checked, as an absolute file path."""
    from sim.altimeter_products import load_product, product_path

    if text is None:
        return None
    path = product_path(text, Path.cwd())
    if not path.is_file():
        raise TellsimError(f"official altimeter product file not found: {path}")
    load_product(path.resolve())
    return str(path.resolve())


def _check_spec(spec) -> None:
    """Fail early, before any flight, on what would fail every flight: the checks `fly` makes."""
    from estimator.presets import PRESETS
    from sim.flight_computer import check_flight_computer, estimator_configuration
    from sim.loop import check_controller_rate
    from sim.rocket import load_rocket
    from sim.sensors.suite import load_suite

    if spec.estimator not in PRESETS:
        raise TellsimError(f"unknown estimator {spec.estimator!r} (known: {', '.join(PRESETS)})")
    check_controller_rate(spec.controller_rate_hz)
    rocket = load_rocket(Path(spec.rocket_path))
    if spec.mode != "truth" and not rocket.has_airbrakes:
        raise TellsimError(
            f"{rocket.source} has no [airbrakes]: a closed-loop campaign has nothing to control; use --mode truth"
        )
    if spec.mode != "truth":
        suite = load_suite(Path(spec.suite_path))
        config = estimator_configuration(
            spec.estimator,
            Path(spec.estimator_config_path) if spec.estimator_config_path else None,
            rocket.launch.elevation_m,
        )
        check_flight_computer(config, suite)


def _compare_overrides(path: Path) -> dict:
    from sim.config_reader import read_toml

    data = read_toml(path)
    table = data.get("fly", {})
    allowed = {
        "estimator",
        "estimator_config",
        "controller",
        "controller_rate",
        "mach_limit",
        "sensors",
        "hold_deadband",
        "hold_authority",
    }
    unknown = set(table) - allowed
    if unknown or set(data) - {"fly"}:
        raise TellsimError(
            f"{path}: a --compare configuration has [fly] with {', '.join(sorted(allowed))}; "
            f"unknown: {', '.join(sorted(unknown | (set(data) - {'fly'})))}"
        )
    out = dict(table)
    for key in ("estimator_config", "sensors"):
        if key in out:
            out[key] = str((path.parent / out[key]).resolve()) if not Path(out[key]).is_absolute() else out[key]
    return out


def run_score(args) -> int:
    from sim.campaign import ROW_KEYS, format_cell, run_campaign
    from sim.campaign_store import CampaignDirectory

    if args.scheduler and args.dask_local:
        raise TellsimError("give --scheduler or --dask-local, not both")
    if args.scheduler:
        _check_scheduler_address(args.scheduler)
    specs = (
        [(_spec(args), args.out)]
        if not args.compare
        else [(_spec(args, path.stem, _compare_overrides(path)), args.out / path.stem) for path in args.compare]
    )
    if len({label for label, _ in ((s.label, o) for s, o in specs)}) != len(specs):
        raise TellsimError("--compare configurations need different file names (they name the results)")
    all_failed = []
    for spec, out in specs:
        with CampaignDirectory(out, campaign_configuration(spec, args), args.resume) as store:
            done = {int(r["index"]) for r in store.read_rows(ROW_KEYS)}
            todo = [i for i in range(args.runs) if i not in done]
            workers = max(1, min(args.workers, len(todo)))
            where = (
                "dask " + (args.scheduler or "local") if args.scheduler or args.dask_local else f"{workers} worker(s)"
            )
            print(
                f"campaign {spec.label}: {args.runs} flights, {len(done)} already in {store.flights}, flying "
                f"{len(todo)} ({where})",
                flush=True,
            )
            progress = _Progress(len(todo), time.perf_counter())
            for n, row in enumerate(run_campaign(spec, todo, workers, args.scheduler, args.dask_local), 1):
                store.append_row(ROW_KEYS, row, format_cell)
                progress(n, row)
            progress.finish()
            # in flight order, not the workers' completion order: the file and the report are the
            # same every run
            store.sort_rows(ROW_KEYS)
            rows = sorted((r for r in store.read_rows(ROW_KEYS) if int(r["index"]) < args.runs), key=_flight_index)
            _report(rows, out, spec, args)
            if rows and all(r["status"] != "ok" for r in rows):
                all_failed.append((spec.label, rows))
    if args.compare:
        _compare_report(specs, args)
    if all_failed:
        label, rows = all_failed[0]
        error, count = _errors_by_count(rows)[0]
        raise TellsimError(
            f"campaign {label}: every one of its {len(rows)} flights failed, {count} of them with "
            f"{error!r}; see its report.md"
        )
    return 0


def campaign_configuration(spec, args) -> dict:
    """Everything that changes a campaign's flights, with a hash of the bytes of each input file,
    as DIR/campaign.json keeps it; --runs and --workers are kept too but may change on resume."""
    from dataclasses import asdict

    from sim.campaign_store import file_digest

    config = asdict(spec)
    for key in ("rocket_path", "suite_path", "estimator_config_path", "altimeter"):
        config[key.replace("_path", "") + "_sha256"] = file_digest(config[key])
    config["dispersions_sha256"] = file_digest(args.dispersions) if args.dispersions else None
    config["runs"], config["workers"] = args.runs, args.workers
    config["flight_precision"] = precision.requested()
    return _json_safe(config)


def _json_safe(value):
    """Tuples as lists (JSON has none), so a configuration equals itself after a round trip."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def _check_scheduler_address(address: str) -> None:
    """A Dask scheduler address is PROTOCOL://HOST[:PORT]."""
    import re

    if not re.fullmatch(r"(tcp|tls|inproc|ucx|ws|wss)://[^\s:/]+(:\d{1,5})?", address):
        raise TellsimError(f"--scheduler {address!r}: expected tcp://HOST:PORT")


class _Progress:
    """A progress bar on a terminal; a line every 10 % otherwise (a log file stays readable)."""

    def __init__(self, total: int, started: float):
        self.total, self.started = total, started
        self.tty = sys.stderr.isatty()
        self.next_line = 0.1

    def __call__(self, n: int, row: dict) -> None:
        elapsed = time.perf_counter() - self.started
        rate = n / elapsed if elapsed > 0 else 0.0
        eta = (self.total - n) / rate if rate > 0 else 0.0
        status = "" if row.get("status") == "ok" else " (last failed)"
        text = f"{n}/{self.total}  {rate * 60:.1f} flights/min  ETA {int(eta // 60)}:{int(eta % 60):02d}{status}"
        if self.tty:
            filled = int(30 * n / max(self.total, 1))
            sys.stderr.write(f"\r  [{'#' * filled}{'.' * (30 - filled)}] {text}   ")
            sys.stderr.flush()
        elif n >= self.next_line * self.total - 1e-9:
            sys.stderr.write(f"  {text}\n")
            sys.stderr.flush()
            while self.next_line * self.total <= n + 1e-9:
                self.next_line += 0.1

    def finish(self) -> None:
        if self.tty and self.total:
            sys.stderr.write("\n")


def _errors_by_count(rows: list[dict]) -> list[tuple[str, int]]:
    """The failed flights' errors, most frequent first, numbers replaced by # (one cause, one line)."""
    import re
    from collections import Counter

    counts = Counter(
        re.sub(r"[-+]?\d[\d.]*(e[-+]?\d+)?", "#", r.get("error") or "unknown").strip()
        for r in rows
        if r["status"] != "ok"
    )
    return counts.most_common()


def _flight_index(row: dict) -> int:
    return int(row["index"])


def summary_figures(rows: list[dict]) -> dict:
    """The campaign's figures, over its flights in index order (a mean's last digits depend on the
    order it sums in; the workers finish flights in any order)."""
    import numpy as np

    from sim.campaign import numeric

    rows = sorted(rows, key=_flight_index)
    ok = [r for r in rows if r["status"] == "ok"]
    points = numeric(ok, "points")
    out = {"flights": len(rows), "failed": len(rows) - len(ok)}
    if len(ok):
        out.update(
            {
                "scoring": ok[0].get("scoring", ""),
                "mean_points": float(np.nanmean(points)),
                "median_points": float(np.nanmedian(points)),
                "p5_points": float(np.nanpercentile(points, 5)),
                "mean_abs_apogee_error_m": float(np.nanmean(np.abs(numeric(ok, "apogee_error_m")))),
            }
        )
        lost = numeric(ok, "points_lost_to_estimation")
        if np.isfinite(lost).any():
            out["mean_points_lost_to_estimation"] = float(np.nanmean(lost))
            out["mean_points_oracle"] = float(np.nanmean(numeric(ok, "points_oracle")))
        for scale in ("official", "geometric"):
            pts = numeric(ok, f"points_{scale}")
            if np.isfinite(pts).any():
                out[f"{scale}_scoring"] = {
                    "mean_points": float(np.nanmean(pts)),
                    "median_points": float(np.nanmedian(pts)),
                    "p5_points": float(np.nanpercentile(pts, 5)),
                }
        for key in ("brake_travel_strokes", "brake_reversals"):
            values = numeric(ok, key)
            if np.isfinite(values).any():
                out[key] = {"median": float(np.nanmedian(values)), "p95": float(np.nanpercentile(values, 95))}
        recovered = [r.get("recovered", "") for r in ok]
        if any(recovered):
            drift = numeric(ok, "drift_m")
            problems: dict[str, int] = {}
            for r in ok:
                for p in filter(None, (r.get("recovery_problems") or "").split("; ")):
                    key = p.split(" at ")[0].split(" (")[0]
                    problems[key] = problems.get(key, 0) + 1
            out["recovered"] = {
                "flights": sum(v == "True" for v in recovered),
                "of": len(ok),
                "drift_median_m": float(np.nanmedian(drift)),
                "drift_p95_m": float(np.nanpercentile(drift, 95)),
                "problems": sorted(problems.items(), key=lambda kv: -kv[1]),
            }
        ratio = numeric(ok, "apogee_official_agl_m") / numeric(ok, "apogee_agl_m")
        if np.isfinite(ratio).any():
            out["official_to_geometric_ratio"] = {
                "mean": float(np.nanmean(ratio)),
                "std": float(np.nanstd(ratio)),
                "p5": float(np.nanpercentile(ratio, 5)),
                "p95": float(np.nanpercentile(ratio, 95)),
            }
    return out


def points_by_fault(rows: list[dict]) -> list[tuple[str, int, float, float]]:
    """(group, flights, mean points, mean apogee error) for the finished flights without any
    sensor fault and for each SENSOR:KIND that happened (scheduled failures are dropouts); a flight
    with two faults counts in both. Empty when no flight had a fault."""
    import numpy as np

    from sim.campaign import numeric

    ok = [r for r in rows if r["status"] == "ok"]
    groups: dict[str, list[dict]] = {}
    for row in ok:
        kinds = {item.split("@")[0] for item in row.get("sensor_faults", "").split(";") if item}
        kinds |= {item.split("@")[0] + ":dropout" for item in row.get("failures", "").split(";") if item}
        for kind in sorted(kinds) or ["no fault"]:
            groups.setdefault(kind, []).append(row)
    if set(groups) <= {"no fault"}:
        return []
    order = ["no fault"] * ("no fault" in groups) + sorted(k for k in groups if k != "no fault")
    return [
        (
            k,
            len(groups[k]),
            float(np.mean(numeric(groups[k], "points"))),
            float(np.mean(numeric(groups[k], "apogee_error_m"))),
        )
        for k in order
    ]


def _report(rows: list[dict], out: Path, spec, args) -> None:
    import json

    from sim.campaign_plots import plot_campaign
    from sim.campaign_store import write_atomically

    figures = summary_figures(rows)
    lines = [
        f"# Campaign {spec.label}: {figures['flights']} flights, seed {spec.seed}, mode {spec.mode}",
        "",
        f"Estimator {spec.estimator}, controller {spec.controller} at {spec.controller_rate_hz:g} Hz "
        f"(hold deadband {spec.hold_deadband_m:g} m, authority {spec.hold_authority_m:g} m); "
        f"dispersions {args.dispersions or 'sim/configs/dispersions.toml'}.",
        "",
    ]
    for key in (
        "mean_points",
        "median_points",
        "p5_points",
        "mean_points_oracle",
        "mean_points_lost_to_estimation",
        "mean_abs_apogee_error_m",
        "failed",
    ):
        if key in figures:
            value = figures[key]
            lines.append(
                f"- {key.replace('_', ' ')}: {value:.2f}"
                if isinstance(value, float)
                else f"- {key.replace('_', ' ')}: {value}"
            )
    if "official_scoring" in figures and "geometric_scoring" in figures:
        lines += [
            "",
            f"The same flights under both rules (the flight computer aimed at the {figures['scoring']} "
            "apogee; `points` above are scored by that rule):",
            "",
            "| scored by | mean points | median | 5th percentile |",
            "|---|---|---|---|",
        ]
        for scale in ("official", "geometric"):
            s = figures[f"{scale}_scoring"]
            lines.append(
                f"| {scale} apogee | {s['mean_points']:.2f} | {s['median_points']:.2f} | {s['p5_points']:.2f} |"
            )
    if "brake_travel_strokes" in figures:
        t, r = figures["brake_travel_strokes"], figures["brake_reversals"]
        lines += [
            "",
            f"Airbrake: travel median {t['median']:.2f} strokes (95th percentile {t['p95']:.2f}), "
            f"reversals median {r['median']:.0f} (95th percentile {r['p95']:.0f}).",
        ]
    if "recovered" in figures:
        r = figures["recovered"]
        lines += [
            "",
            f"Recovery: {r['flights']} of {r['of']} flights recovered; drift median {r['drift_median_m']:.0f} m "
            f"(95th percentile {r['drift_p95_m']:.0f} m); landing ellipses in landing.png and landing.kml.",
        ]
        if r.get("problems"):
            lines += [f"- {n} x {p}" for p, n in r["problems"]]
    if "official_to_geometric_ratio" in figures:
        r = figures["official_to_geometric_ratio"]
        lines += [
            "",
            f"Official reading / geometric apogee: mean {r['mean']:.4f}, std {r['std']:.4f}, "
            f"5th-95th percentile {r['p5']:.4f}-{r['p95']:.4f}.",
        ]
    by_fault = points_by_fault(rows)
    if by_fault:
        lines += [
            "",
            "Points by sensor fault (a flight with two faults counts in both):",
            "",
            "| fault | flights | mean points | mean apogee error [m] |",
            "|---|---|---|---|",
        ]
        lines += [f"| {k} | {n} | {p:.2f} | {e:+.1f} |" for k, n, p, e in by_fault]
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        groups = _errors_by_count(rows)
        figures["failures"] = [{"error": e, "flights": n} for e, n in groups]
        lines += [
            "",
            f"Failed flights: {len(failed)} of {len(rows)}, by error (numbers as #):",
            "",
            "| flights | error |",
            "|---|---|",
        ] + [f"| {n} | {e} |" for e, n in groups]
        lines += ["", "The first of them:", ""] + [f"- {r['index']}: {r['error']}" for r in failed[:20]]
    else:
        lines += ["", f"Failed flights: 0 of {len(rows)}."]
    write_atomically(out / "report.md", "\n".join(lines) + "\n")
    write_atomically(out / "summary.json", json.dumps(figures, indent=2, allow_nan=False) + "\n")
    if not args.no_plots and figures.get("flights", 0) - figures.get("failed", 0) > 1:
        plot_campaign(rows, out / "campaign.png", f"campaign {spec.label}: {figures['flights']} flights")
    if "recovered" in figures:
        _landing_outputs(rows, out, spec, args.no_plots)
    if "mean_points" not in figures:
        print(f"  {spec.label}: no flight finished; {figures['failed']} failed -> {out}/report.md")
        return
    print(
        f"  {spec.label}: mean {figures['mean_points']:.1f}, median {figures['median_points']:.1f}, 5th percentile "
        f"{figures['p5_points']:.1f} points ({figures.get('scoring', '')} scoring)"
        + (
            f"; lost to estimation {figures['mean_points_lost_to_estimation']:.2f}"
            if "mean_points_lost_to_estimation" in figures
            else ""
        )
        + f"; {figures['failed']} failed -> {out}/report.md"
    )


def _landing_outputs(rows: list[dict], out: Path, spec, no_plots: bool) -> None:
    """landing.kml (always: it is a briefing document) and landing.png of the recorded landings."""
    import numpy as np

    from sim.campaign import numeric
    from sim.campaign_store import write_atomically
    from sim.landing import landing_kml, plot_landings
    from sim.rocket import load_rocket

    ok = [r for r in rows if r["status"] == "ok" and r.get("landing_north_m", "") != ""]
    if not ok:
        return
    rocket = load_rocket(Path(spec.rocket_path))
    north, east = numeric(ok, "landing_north_m"), numeric(ok, "landing_east_m")
    recovered = np.array([r.get("recovered") == "True" for r in ok])
    radius = rocket.recovery.range_radius_m if rocket.recovery else None
    title = f"campaign {spec.label}: {len(ok)} landings, {recovered.sum()} recovered"
    write_atomically(
        out / "landing.kml",
        landing_kml(north, east, rocket.launch.latitude_deg, rocket.launch.longitude_deg, title, radius),
    )
    if not no_plots:
        plot_landings(north, east, out / "landing.png", title, radius, recovered)


def paired_difference(a: np.ndarray, b: np.ndarray) -> tuple[float, float, int]:
    """Mean of b - a over the flights both finished, and its 95 % half-width (t-distribution)."""
    import numpy as np
    from scipy import stats

    d = b - a
    d = d[np.isfinite(d)]
    n = len(d)
    if n < 2:
        return (float(d.mean()) if n else float("nan")), float("nan"), n
    half = float(stats.t.ppf(0.975, n - 1) * d.std(ddof=1) / math.sqrt(n))
    return float(d.mean()), half, n


def _compare_report(specs, args) -> None:
    import numpy as np

    from sim.campaign import numeric, read_rows

    tables = {}
    for spec, out in specs:
        rows = {int(r["index"]): r for r in read_rows(out / "flights.csv") if r["status"] == "ok"}
        tables[spec.label] = rows
    base_label = specs[0][0].label
    common = sorted(set.intersection(*(set(t) for t in tables.values())))
    lines = [
        f"# Paired comparison on {len(common)} common flights (seed {args.seed})",
        "",
        "| configuration | mean points | difference to " + base_label + " | 95 % CI |",
        "|---|---|---|---|",
    ]
    base = numeric([tables[base_label][i] for i in common], "points")
    for spec, _ in specs:
        pts = numeric([tables[spec.label][i] for i in common], "points")
        diff, half, n = paired_difference(base, pts)
        lines.append(f"| {spec.label} | {np.nanmean(pts):.2f} | {diff:+.2f} | +-{half:.2f} |")
    from sim.campaign_store import write_atomically

    write_atomically(args.out / "comparison.md", "\n".join(lines) + "\n")
    print("\n".join(lines[2:]))
    print(f"  -> {args.out}/comparison.md")
