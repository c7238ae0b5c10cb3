"""Figure: the nominal flight's airbrake before and after the servo work (issue 21).

Before: a constant 2 /s rate limit and no hold rules (the controller chased centimetres of
estimator noise with full strokes in the last seconds). After: the servo model (torque-speed line
against the hinge moment, backlash) and the hold rules (1 m deadband, 1 m authority floor).

    .venv/bin/python scripts/plot_brake_travel.py [--out scripts/figures/brake_travel.png]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "scripts" / "figures" / "brake_travel.png")
    args = parser.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sim.actuator_metrics import actuator_metrics, hinge_moment_nm
    from sim.closed_loop import closed_loop_flights, closed_loop_summary
    from sim.dispersions import load_dispersions
    from sim.model_files import DEFAULT_ROCKET
    from sim.rocket import load_rocket
    from sim.sensors.suite import DEFAULT_SUITE, load_suite
    from tests.test_closed_loop import default_day, setup_for

    tell = load_rocket(DEFAULT_ROCKET)
    lapse = load_dispersions().mean_day()[2]
    cases = {
        "before: 2 /s rate limit, no hold rules": (
            replace(tell, airbrakes=replace(tell.airbrakes, servo=None)),
            dict(hold_deadband_m=0.0, hold_authority_m=0.0),
        ),
        "after: servo model, hold rules": (tell, {}),
    }
    fig, axes = plt.subplots(2, 1, figsize=(11, 7.5), sharex=True)
    for (label, (rocket, holds)), colour in zip(cases.items(), ("tab:red", "tab:blue")):
        results = closed_loop_flights(
            rocket,
            default_day(rocket),
            load_suite(DEFAULT_SUITE),
            1,
            setup_for(tell, lapse, **holds),
            "closed",
            compare=False,
        )
        main_flight = results["closed"]
        s = closed_loop_summary(results, rocket, "closed")
        m = actuator_metrics(main_flight.record, rocket)
        c = main_flight.record.columns
        shown = c["time_s"] >= 3.0
        axes[0].plot(
            c["time_s"][shown],
            c["airbrake_pos"][shown],
            color=colour,
            lw=1.0,
            label=f"{label}: {m['brake_travel_strokes']:.2f} strokes, {m['brake_reversals']} reversals, "
            f"{s['points']:.1f} points",
        )
        moment = hinge_moment_nm(main_flight.record, tell)
        axes[1].plot(c["time_s"][shown], moment[shown], color=colour, lw=1.0, label=label)
    axes[1].axhline(tell.airbrakes.servo.stall_torque_nm, color="k", ls="--", lw=0.8, label="stall torque")
    axes[0].set_ylabel("airbrake position [-]")
    axes[1].set_ylabel("hinge moment at the servo [N m]")
    axes[1].set_xlabel("time since ignition [s]")
    axes[0].set_title("Tell, nominal flight on the default day: the airbrake a servo is asked to fly")
    for ax, where in zip(axes, ("upper left", "upper right")):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc=where)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
