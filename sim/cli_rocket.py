"""`tellsim rocket check FILE`: a rocket file's derived stability, masses and drag, without flying."""

from __future__ import annotations

from pathlib import Path

CHECK_RESULT_NAMES = frozenset({"drag.png", "rocket.json"})


def add_command(sub, parser_class) -> None:
    rocket = sub.add_parser("rocket", help="inspect a rocket description without flying it")
    actions = rocket.add_subparsers(dest="rocket_command", required=True, parser_class=parser_class)
    check = actions.add_parser("check", help="validate a rocket TOML and print CG, CP, static margin, masses")
    check.add_argument("file", type=Path, help="rocket description TOML")
    check.add_argument(
        "--out",
        type=Path,
        default=None,
        help="write rocket.json and the drag plot drag.png here (default runs/rocket-NAME)",
    )
    check.add_argument("--no-plots", action="store_true", help="print only")

    ork = sub.add_parser("import-ork", help="write a rocket TOML from an OpenRocket design (.ork) to stdout")
    ork.add_argument("design", type=Path, help="OpenRocket .ork file")
    ork.add_argument(
        "--motor",
        type=Path,
        required=True,
        metavar="FILE",
        help="the design's motor as a RASP .eng (masses from its header) or CSV thrust curve",
    )
    ork.add_argument(
        "--motor-masses",
        default=None,
        metavar="PROPELLANT,TOTAL",
        help="motor masses in kg (needed with a CSV thrust curve)",
    )
    ork.add_argument(
        "--cd",
        required=True,
        metavar="VALUE|FILE",
        help="drag: a constant Cd or a CSV of mach, cd rows (a .ork holds none)",
    )


def _cd_entry(text: str) -> str:
    from sim.errors import TellsimError

    try:
        value = float(text)
    except ValueError:
        if not Path(text).is_file():
            raise TellsimError(f"--cd: neither a number nor a file: {text!r}") from None
        return f'{{ file = "{Path(text).resolve()}" }}'
    if not 0.05 <= value <= 3.0:
        raise TellsimError(f"--cd: a drag coefficient of {value:g} is not plausible (0.05..3)")
    return f"{{ mach = [0.0, 2.0], cd = [{value:g}, {value:g}] }}"


def run_import_ork(args) -> int:
    import sys

    from sim.errors import TellsimError
    from sim.ork_import import design_to_toml, read_design

    if not args.motor.is_file():
        raise TellsimError(f"--motor: thrust curve not found: {args.motor}")
    masses = None
    if args.motor_masses is not None:
        try:
            masses = tuple(float(v) for v in args.motor_masses.split(","))
        except ValueError:
            masses = ()
        if len(masses) != 2 or not 0 < masses[0] <= masses[1]:
            raise TellsimError(
                f"--motor-masses: expected PROPELLANT,TOTAL in kg with 0 < propellant <= total, "
                f"got {args.motor_masses!r}"
            )
    cd = _cd_entry(args.cd)
    design = read_design(args.design)
    text = design_to_toml(design, args.design, args.motor.resolve(), cd, masses)
    for note in design.notes:
        sys.stderr.write(f"note: {note}\n")
    sys.stdout.write(text)
    return 0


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
