"""What a flight asks of the airbrake's servo, from the truth record.

- travel: total distance moved, in full strokes (0 -> 1 is one), sum |pos[k+1] - pos[k]|;
- reversals: how often the motion changes direction (consecutive moves of opposite sign;
  steps that do not move are skipped);
- time at the rate limit: steps moving at the servo's rate (within 1 %), times dt: opening at
  the torque-speed line's rate against the hinge moment (sim.rocket.Servo), closing at the no-load
  rate; without a servo, the constant rate limit both ways;
- with a servo: the peak hinge moment and its fraction of the stall torque, and the time stalled
  (the hinge moment at 95 % of the stall torque or more, so it opens at under 5 % of its no-load
  rate, while the command asks to open further: the servo creeps towards the stall, never past it).

The hinge moment is M_h = q S_ref dCd(position, Mach) lever, from the truth's dynamic pressure,
Mach and position (the brake table interpolated bilinearly, as JSBSim does). Every reversal costs
current, heat and wear; a servo is sized from these numbers (issue 21).
"""

from __future__ import annotations

import numpy as np

MOVING = 1e-9  # a step that moves less than this does not count as motion
STALLED = 0.95  # opening at under 5 % of the no-load rate (the hinge moment near the stall torque): stalled


def brake_delta_cd(airbrakes, position: np.ndarray, mach: np.ndarray) -> np.ndarray:
    """dCd(position, Mach): bilinear in the rocket description's brake table, clamped at its edges."""
    rows = np.array([np.interp(mach, airbrakes.mach, row) for row in airbrakes.delta_cd])  # [deployment, k]
    d = np.asarray(airbrakes.deployment)
    pos = np.clip(position, d[0], d[-1])
    i = np.clip(np.searchsorted(d, pos, side="right") - 1, 0, len(d) - 2)
    f = (pos - d[i]) / (d[i + 1] - d[i])
    k = np.arange(len(pos))
    return rows[i, k] + f * (rows[i + 1, k] - rows[i, k])


def hinge_moment_nm(record, rocket) -> np.ndarray | None:
    """The flaps' hinge moment at each truth row (None without a servo)."""
    servo = rocket.airbrakes.servo
    if servo is None:
        return None
    c = record.columns
    return servo.hinge_moment_nm(
        c["dynamic_pressure_pa"],
        brake_delta_cd(rocket.airbrakes, c["airbrake_pos"], c["mach"]),
        rocket.reference_area_m2,
    )


def actuator_metrics(record, rocket) -> dict[str, float]:
    c, dt = record.columns, record.dt_s
    position, command = np.asarray(c["airbrake_pos"], dtype=float), np.asarray(c["airbrake_cmd"], dtype=float)
    steps = np.diff(position)
    moves = steps[np.abs(steps) > MOVING]
    signs = np.sign(moves)
    brakes = rocket.airbrakes
    rate = np.full(len(steps), brakes.rate_limit_per_s)
    out = {
        "brake_travel_strokes": float(np.sum(np.abs(steps))),
        "brake_reversals": int(np.count_nonzero(signs[1:] != signs[:-1])) if len(signs) > 1 else 0,
    }
    moment = hinge_moment_nm(record, rocket)
    if moment is not None:
        servo = brakes.servo
        opening = steps > 0
        rate[opening] = servo.opening_rate_per_s(brakes.rate_limit_per_s, moment[:-1][opening])  # FCS: last step's
        stalled = (moment >= STALLED * servo.stall_torque_nm) & (command > position + servo.backlash)
        out.update(
            {
                "brake_peak_hinge_moment_nm": float(np.max(moment)),
                "brake_peak_hinge_to_stall": float(np.max(moment) / servo.stall_torque_nm),
                "brake_stalled_s": float(np.count_nonzero(stalled) * dt),
            }
        )
    at_limit = (np.abs(steps) > MOVING) & (np.abs(steps) >= 0.99 * rate * dt)
    out["brake_time_at_rate_limit_s"] = float(np.count_nonzero(at_limit) * dt)
    return out
