"""What a rocket file implies before it flies: masses, CG, CP, static margin, motor, drag.

`tellsim rocket check FILE` prints `rocket_report` and draws `plot_rocket_drag`. The figures come
from the validated `Rocket` (sim/rocket.py): the CP is Barrowman's (sim/barrowman.py) unless the file
gives `cp_m`; the CG moves as the propellant burns (propellant CG fixed at the motor centre):

    x_cg(m_p) = (m_a x_a + (m_case + m_p) x_motor) / (m_a + m_case + m_p)
    static margin = (x_cp - x_cg) / d            (calibres; Barrowman 1967, NASA TN D-4014 convention)
"""

from __future__ import annotations

import math
from pathlib import Path

from sim.motor import G0_MPS2

MOTOR_CLASSES = "ABCDEFGHIJKLMNOPQRSTUVWXYZ"
STATIC_MARGIN_MIN_CAL = 1.0  # below this at lift-off: weathercocks poorly / unstable
STATIC_MARGIN_HIGH_CAL = 4.0  # above this: strong weathercocking in wind


def motor_class(total_impulse_ns: float) -> str:
    """NAR/TRA impulse class: A is 1.26-2.5 N s, and each letter doubles (1.25 * 2^k < I <= 2.5 * 2^k)."""
    if total_impulse_ns <= 2.5:
        return "A or less"
    index = math.ceil(math.log2(total_impulse_ns / 2.5))
    return MOTOR_CLASSES[min(index, len(MOTOR_CLASSES) - 1)]


def rocket_report(rocket) -> dict:
    """The derived figures of a rocket, SI, keys with units in their names."""
    motor = rocket.motor
    liftoff_cg = rocket.cg_m(motor.propellant_mass_kg)
    burnout_cg = rocket.cg_m(0.0)
    impulse = motor.curve.total_impulse_ns
    burn = motor.curve.burn_time_s
    return {
        "name": rocket.name,
        "length_m": rocket.length_m,
        "diameter_m": rocket.diameter_m,
        "reference_area_m2": rocket.reference_area_m2,
        "liftoff_mass_kg": rocket.liftoff_mass_kg,
        "burnout_mass_kg": rocket.burnout_mass_kg,
        "propellant_mass_kg": motor.propellant_mass_kg,
        "cg_liftoff_m": liftoff_cg,
        "cg_burnout_m": burnout_cg,
        "cp_m": rocket.cp_m,
        "normal_force_slope_per_rad": rocket.normal_force_slope_per_rad,
        "static_margin_liftoff_cal": rocket.static_margin_cal(motor.propellant_mass_kg),
        "static_margin_burnout_cal": rocket.static_margin_cal(0.0),
        "pitch_damping_cmq": rocket.pitch_damping_cmq,
        "motor_total_impulse_ns": impulse,
        "motor_class": motor_class(impulse),
        "motor_burn_time_s": burn,
        "motor_average_thrust_n": impulse / burn,
        "motor_peak_thrust_n": float(motor.curve.thrust_n.max()),
        "liftoff_thrust_to_weight": float(motor.curve.thrust_n.max()) / (rocket.liftoff_mass_kg * G0_MPS2),
        "cd_at_mach_0_3": rocket.cd_at(0.3),
        "cd_at_mach_0_8": rocket.cd_at(0.8),
        "has_airbrakes": rocket.has_airbrakes,
        "has_recovery": rocket.recovery is not None,
        "target_apogee_agl_m": rocket.target_apogee_agl_m,
    }


def report_warnings(report: dict) -> list[str]:
    """Things a reviewer would question (not errors: the file is valid)."""
    out = []
    if report["static_margin_liftoff_cal"] < STATIC_MARGIN_MIN_CAL:
        out.append(
            f"static margin at lift-off {report['static_margin_liftoff_cal']:.2f} cal is below "
            f"{STATIC_MARGIN_MIN_CAL:g}: marginally stable"
        )
    if report["static_margin_burnout_cal"] > STATIC_MARGIN_HIGH_CAL:
        out.append(
            f"static margin at burnout {report['static_margin_burnout_cal']:.2f} cal is above "
            f"{STATIC_MARGIN_HIGH_CAL:g}: it will weathercock strongly in wind"
        )
    if report["liftoff_thrust_to_weight"] < 5.0:
        out.append(f"peak thrust-to-weight {report['liftoff_thrust_to_weight']:.1f} is below 5: a slow rail exit")
    return out


def format_report(report: dict) -> str:
    r = report
    lines = [
        f"{r['name']}: {r['length_m']:.3f} m long, {r['diameter_m'] * 1000:.1f} mm diameter "
        f"(reference area {r['reference_area_m2'] * 1e4:.1f} cm^2)",
        f"  mass           {r['liftoff_mass_kg']:.3f} kg at lift-off, {r['burnout_mass_kg']:.3f} kg at burnout "
        f"({r['propellant_mass_kg']:.3f} kg propellant)",
        f"  CG             {r['cg_liftoff_m']:.3f} m at lift-off, {r['cg_burnout_m']:.3f} m at burnout (from the nose)",
        f"  CP             {r['cp_m']:.3f} m, CNa {r['normal_force_slope_per_rad']:.2f} /rad, "
        f"Cmq {r['pitch_damping_cmq']:.1f}",
        f"  static margin  {r['static_margin_liftoff_cal']:.2f} cal at lift-off, "
        f"{r['static_margin_burnout_cal']:.2f} cal at burnout",
        f"  motor          {r['motor_class']} class, {r['motor_total_impulse_ns']:.0f} N s over "
        f"{r['motor_burn_time_s']:.2f} s ({r['motor_average_thrust_n']:.0f} N mean, {r['motor_peak_thrust_n']:.0f} N "
        f"peak, peak thrust/weight {r['liftoff_thrust_to_weight']:.1f})",
        f"  drag           Cd {r['cd_at_mach_0_3']:.3f} at Mach 0.3, {r['cd_at_mach_0_8']:.3f} at Mach 0.8",
        f"  airbrakes      {'yes' if r['has_airbrakes'] else 'none (truth and open-loop flights only)'}; "
        f"recovery {'yes' if r['has_recovery'] else 'none (flights end at apogee)'}; "
        f"target {r['target_apogee_agl_m']:.0f} m AGL",
    ]
    lines += [f"  warning        {w}" for w in report_warnings(report)]
    return "\n".join(lines)


def plot_rocket_drag(rocket, path: Path) -> None:
    """Cd(Mach) power off (and on), and the airbrake increment at full and half deployment."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    mach = np.linspace(0.0, max(1.2, max(rocket.cd_mach)), 241)
    fig, ax = plt.subplots(figsize=(8, 4.8))
    ax.plot(mach, [rocket.cd_at(m) for m in mach], color="k", lw=2, label="power off")
    if rocket.cd_power_on is not None:
        ax.plot(mach, [rocket.cd_at(m, burning=True) for m in mach], color="tab:red", lw=1.5, label="power on")
    ax.plot(rocket.cd_mach, rocket.cd_power_off, "k.", ms=4, label="table points")
    if rocket.has_airbrakes:
        for deployment, style in ((0.5, "--"), (1.0, "-")):
            total = [rocket.cd_at(m) + rocket.airbrakes.delta_cd_at(deployment, m) for m in mach]
            ax.plot(mach, total, style, color="tab:blue", lw=1.2, label=f"airbrakes {deployment:.0%} (total)")
    ax.set_xlabel("Mach")
    ax.set_ylabel("Cd (on the body cross-section)")
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")  # the curves sit above Cd 0.2: the corner below them is free
    ax.set_title(f"{rocket.name}: drag coefficient (extrapolated flat beyond the table)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
