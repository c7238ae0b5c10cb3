"""`tellsim compare-log CASE.toml`: fly a validation case and compare it with the real flight's log.

A case file holds a run configuration ([fly], the same keys as `tellsim fly --config`) and the
log ([log]):

    [log]
    file = "flight/flight_data.csv"       # relative to the case file
    format = "csv"                        # csv | rrc3 | altos | altos_gps | gnss_ft_msl (sim/log_compare.py)
    columns = "time=ts,height=filtered_altitude_AGL"   # csv only
    height = "barometric"                 # barometric: against the official altimeter; geometric: GNSS
    official_apogee_agl_m = 3015.0        # optional: the flight card's number, reported beside
    source = "..."                        # optional: where the log comes from

Several logs of one flight (a barometric altimeter and a GNSS) are `[[log]]` tables, one per kind.
"""

from __future__ import annotations

import json
from pathlib import Path

COMPARE_RESULT_NAMES = frozenset({"flight", "compare.json", "compare_barometric.png", "compare_geometric.png"})


def add_command(sub) -> None:
    cmp = sub.add_parser("compare-log", help="fly a validation case and compare it with its real flight log")
    cmp.add_argument("case", type=Path, help="case TOML: [fly] run configuration and [log] (or [[log]], one per kind)")
    cmp.add_argument("--out", type=Path, default=None, help="output directory (default runs/compare-CASE)")
    cmp.add_argument("--no-plots", action="store_true", help="write only compare.json and the flight's data")


def read_log_tables(case: Path) -> list[dict]:
    """The case's [log] table, or its [[log]] list (at most one log per height kind)."""
    from sim.config_reader import Section, raise_problems, read_toml
    from sim.errors import TellsimError
    from sim.log_compare import HEIGHT_KINDS, LOG_FORMATS

    data = read_toml(case)
    if "log" not in data:
        raise TellsimError(f"{case}: [log] is missing (the flight log to compare with)")
    tables = data["log"] if isinstance(data["log"], list) else [data["log"]]
    problems: list[str] = []
    specs = []
    for i, table in enumerate(tables):
        log = Section(table, "log" if len(tables) == 1 else f"log[{i}]", case, problems)
        specs.append(
            {
                "file": case.parent / log.string("file"),
                "format": log.string("format", choices=LOG_FORMATS),
                "columns": log.string("columns", default="") or None,
                "height": log.string("height", choices=HEIGHT_KINDS),
                "official_apogee_agl_m": log.optional_number("official_apogee_agl_m", positive=True),
                "source": log.string("source", default=""),
            }
        )
        log.finish()
    raise_problems(problems, case)
    kinds = [spec["height"] for spec in specs]
    if len(set(kinds)) != len(kinds):
        raise TellsimError(f"{case}: two logs of {max(kinds, key=kinds.count)} height: give one per kind")
    return specs


def _fly_case(case: Path, out_dir: Path, no_plots: bool) -> None:
    from sim.cli import FLY_DEFAULTS, REPO_ROOT, _fly, _fly_config_layer, _parser

    parser = _parser()
    fly = parser.fly_parser
    fly.set_defaults(**_fly_config_layer(fly, FLY_DEFAULTS, REPO_ROOT))
    fly.set_defaults(**_fly_config_layer(fly, case, case.resolve().parent, other_tables=("log",)))
    args = parser.parse_args(["fly", "--out", str(out_dir)] + (["--no-plots"] if no_plots else []))
    _fly(args)


def _simulated_trace(flight_dir: Path, kind: str):
    """(time, height, vertical speed) of the simulated flight as the log's kind of sensor sees it."""
    import numpy as np

    from sim.log_compare import vertical_speed
    from sim.results import read_columns_csv

    if kind == "barometric":
        trace = read_columns_csv(flight_dir / "altimeter.csv")
        good = np.isfinite(trace["altitude_agl_m"])
        t, h = trace["time_s"][good], trace["altitude_agl_m"][good]
        return t, h, vertical_speed(t, h)
    trace = read_columns_csv(flight_dir / "truth.csv")
    return trace["time_s"], trace["altitude_agl_m"], -trace["v_down_mps"]


def run_compare_log(args) -> int:
    from sim.errors import TellsimError
    from sim.log_compare import compare_with_log, plot_comparison, read_height_log
    from sim.results import staged_output

    if not args.case.is_file():
        raise TellsimError(f"case file not found: {args.case}")
    specs = read_log_tables(args.case)
    logs = [read_height_log(spec["file"], spec["format"], spec["columns"]) for spec in specs]
    out = args.out if args.out is not None else Path("runs") / f"compare-{args.case.resolve().parent.name}"
    results = []
    with staged_output(out, COMPARE_RESULT_NAMES) as staging:
        _fly_case(args.case, staging / "flight", args.no_plots)
        summary = json.loads((staging / "flight" / "summary.json").read_text())
        for spec, log in zip(specs, logs):
            sim_t, sim_h, sim_vz = _simulated_trace(staging / "flight", spec["height"])
            result = compare_with_log(sim_t, sim_h, sim_vz, log, summary.get("burnout_time_s"))
            result.update(
                {
                    "log": str(spec["file"]),
                    "log_height": spec["height"],
                    "log_source": spec["source"],
                    "official_apogee_agl_m": spec["official_apogee_agl_m"],
                }
            )
            if spec["official_apogee_agl_m"] is not None and summary.get("apogee_official_agl_m") is not None:
                result["official_error_percent"] = 100.0 * (
                    summary["apogee_official_agl_m"] / spec["official_apogee_agl_m"] - 1.0
                )
            results.append(result)
            if not args.no_plots:
                title = (
                    f"{summary.get('rocket', args.case.resolve().parent.name)} against {log.name} ({spec['height']})"
                )
                plot_comparison(
                    sim_t, sim_h, sim_vz, log, result, staging / f"compare_{spec['height']}.png", title, spec["height"]
                )
        report = {
            "case": str(args.case),
            "sim_geometric_apogee_agl_m": summary["apogee_agl_m"],
            "sim_official_apogee_agl_m": summary.get("apogee_official_agl_m"),
            "logs": results,
        }
        (staging / "compare.json").write_text(json.dumps(report, indent=2) + "\n")
        written = sorted(p.name for p in staging.iterdir())
    print(f"compare-log: {args.case}")
    for r in results:
        print(f"  {r['log_height']:<10}  {r['log']}")
        print(
            f"    apogee      log {r['log_apogee_agl_m']:.1f} m at {r['log_apogee_time_s']:.2f} s, tellsim "
            f"{r['sim_apogee_agl_m']:.1f} m at {r['sim_apogee_time_s']:.2f} s: {r['apogee_error_m']:+.1f} m "
            f"({r['apogee_error_percent']:+.2f} %)"
        )
        if "official_error_percent" in r:
            print(
                f"    official    flight card {r['official_apogee_agl_m']:.1f} m, tellsim's official altimeter "
                f"{report['sim_official_apogee_agl_m']:.1f} m ({r['official_error_percent']:+.2f} %)"
            )
        print(
            f"    ascent RMS  {r['ascent_height_rms_m']:.1f} m as logged, {r['ascent_height_rms_shifted_m']:.1f} m "
            f"with the log's clock shifted {r['best_time_shift_s']:+.2f} s; vertical speed "
            f"{r['ascent_vertical_speed_rms_mps']:.1f} m/s"
        )
        burn_log = "" if r["log_burnout_time_s"] is None else f", log {r['log_burnout_time_s']:.2f} s"
        print(f"    burnout     tellsim {r['sim_burnout_time_s']:.2f} s{burn_log}")
    print(f"  wrote       {out}/ ({', '.join(written)})")
    return 0
