"""`tellsim rocket check FILE`: a rocket file's derived stability, masses and drag, without flying."""

from __future__ import annotations

from pathlib import Path

CHECK_RESULT_NAMES = frozenset({"drag.png", "rocket.json"})


def add_command(sub, parser_class) -> None:
    rocket = sub.add_parser("rocket", help="inspect a rocket description without flying it")
    actions = rocket.add_subparsers(dest="rocket_command", required=True, parser_class=parser_class)
    check = actions.add_parser("check", help="validate a rocket TOML and print CG, CP, static margin, masses")
    check.add_argument("file", type=Path, help="rocket description TOML")
    check.add_argument("--out", type=Path, default=None,
                       help="write rocket.json and the drag plot drag.png here (default runs/rocket-NAME)")
    check.add_argument("--no-plots", action="store_true", help="print only")


def run_rocket(args) -> int:
    import json

    from sim.results import staged_output
    from sim.rocket import load_rocket
    from sim.rocket_check import format_report, plot_rocket_drag, rocket_report

    rocket = load_rocket(args.file)
    report = rocket_report(rocket)
    out = args.out if args.out is not None else Path("runs") / f"rocket-{rocket.name}"
    with staged_output(out, CHECK_RESULT_NAMES) as staging:
        (staging / "rocket.json").write_text(json.dumps(report, indent=2) + "\n")
        if not args.no_plots:
            plot_rocket_drag(rocket, staging / "drag.png")
    print(format_report(report))
    written = sorted(name for name in CHECK_RESULT_NAMES if not (args.no_plots and name.endswith(".png")))
    print(f"  wrote          {out}/ ({', '.join(written)})")
    return 0
