"""What a flight asks of the airbrake's servo, from the truth's position record.

- travel: total distance moved, in full strokes (0 -> 1 is one), sum |pos[k+1] - pos[k]|;
- reversals: how often the motion changes direction (consecutive moves of opposite sign;
  steps that do not move are skipped);
- time at the rate limit: steps moving at the actuator's rate limit (within 0.1 %), times dt.

Every reversal costs current, heat and wear; a servo is sized from these numbers (issue 21).
"""

from __future__ import annotations

import numpy as np

MOVING = 1e-9          # a step that moves less than this does not count as motion


def actuator_metrics(position: np.ndarray, dt_s: float, rate_limit_per_s: float) -> dict[str, float]:
    steps = np.diff(np.asarray(position, dtype=float))
    moves = steps[np.abs(steps) > MOVING]
    signs = np.sign(moves)
    return {
        "brake_travel_strokes": float(np.sum(np.abs(steps))),
        "brake_reversals": int(np.count_nonzero(signs[1:] != signs[:-1])) if len(signs) > 1 else 0,
        "brake_time_at_rate_limit_s": float(np.count_nonzero(np.abs(steps) >= 0.999 * rate_limit_per_s * dt_s)
                                            * dt_s),
    }
