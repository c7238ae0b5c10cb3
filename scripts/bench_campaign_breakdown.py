"""Where a campaign flight's time goes: a serial closed-loop campaign (no oracle twin) with timers
around the loop's parts, per flight; and the same dispersed flights in truth mode (JSBSim stepped
from compiled code with its truth record, the brakes stowed) as the floor.

    .venv/bin/python scripts/bench_campaign_breakdown.py [--flights 30]
"""

import argparse
import collections
import functools
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
import estimator.flight as ef  # noqa: E402
import sim.actuator_metrics as am  # noqa: E402
import sim.compiled_periods as cp  # noqa: E402
import sim.estimation as es  # noqa: E402
import sim.official_altimeter as oa  # noqa: E402
import sim.recovery as rec  # noqa: E402
import sim.sensor_feed as sf  # noqa: E402
import sim.sensors.stream as ss  # noqa: E402
import sim.truth as tr  # noqa: E402

acc: dict[str, float] = collections.defaultdict(float)
cnt: dict[str, int] = collections.defaultdict(int)


def wrap(owner, name: str, label: str) -> None:
    """Time every call of owner.name under `label` (the module's or class's attribute is replaced)."""
    inner = getattr(owner, name)

    @functools.wraps(inner)
    def timed(*args, **kwargs):
        start = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            acc[label] += time.perf_counter() - start
            cnt[label] += 1

    setattr(owner, name, timed)


wrap(cp.CompiledPeriods, "run", "compiled stretches (JSBSim + sensors + estimator + controller)")
wrap(cp.CompiledPeriods, "for_flight", "stretch set-up")
wrap(sf.SensorFeed, "period", "Python periods: sensors")
wrap(sf.SensorFeed, "finish_period", "Python periods: estimator steps")
wrap(tr.TruthFlight, "advance", "Python periods: JSBSim")
wrap(ss.SensorStream, "__init__", "noise plans (SensorStream)")
wrap(tr.TruthFlight, "record", "truth record conversion")
wrap(tr.TruthFlight, "__init__", "JSBSim load and trim (TruthFlight)")
wrap(ef.FlightEstimator, "__init__", "estimator set-up")
import airbrake.computer as ac  # noqa: E402
import sim.campaign as campaign  # noqa: E402
import sim.closed_loop as cl  # noqa: E402
import sim.flight_computer as fc  # noqa: E402
import sim.mismatch as mm  # noqa: E402
import sim.model_files as mf  # noqa: E402
import sim.scenario as sc  # noqa: E402
from sim.campaign import CampaignSpec, run_campaign  # noqa: E402

wrap(mf, "build_files", "rocket files: built")
wrap(mf, "write_files", "rocket files: written")
wrap(campaign, "draw_flight", "dispersions drawn")
wrap(mm, "true_rocket", "dispersed rocket, scenario")
wrap(sc, "truth_scenario", "dispersed rocket, scenario")
wrap(fc, "flight_computer", "flight computer (estimator and controller configuration)")
wrap(fc, "estimator_configuration", "flight computer (estimator and controller configuration)")
wrap(sf.SensorFeed, "__init__", "sensor feed and bank set-up")
wrap(es.EstimateRecorder, "__init__", "estimate recorder set-up")
wrap(ac.AirbrakeComputer, "__init__", "airbrake computer set-up")
wrap(cl, "predictor_errors", "predictor errors")
wrap(oa, "official_reading", "official altimeter")
wrap(rec, "fly_recovery", "descent and recovery")
wrap(am, "actuator_metrics", "actuator metrics")
wrap(es, "estimate_metrics", "estimator metrics")
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--flights", type=int, default=30)
n = parser.parse_args().flights
spec = CampaignSpec.default(seed=2, mode="closed", with_oracle=False)

list(run_campaign(spec, [100], workers=1))
acc.clear()
cnt.clear()
t0 = time.perf_counter()
rows = list(run_campaign(spec, list(range(n)), workers=1))
total = (time.perf_counter() - t0) / n
print(f"per flight {total * 1000:.0f} ms")
for k, v in sorted(acc.items(), key=lambda kv: -kv[1]):
    print(f"  {k:62s} {v / n * 1000:7.1f} ms  {cnt[k] / n:7.1f} calls")
label = "(sum of the above, none inside another)"
print(f"  {label:62s} {sum(acc.values()) / n * 1000:7.1f}")
label = "the rest (what no timer above covers)"
print(f"  {label:62s} {(total - sum(acc.values()) / n) * 1000:7.1f}")

from dataclasses import replace  # noqa: E402

truth_spec = replace(spec, mode="truth")
list(run_campaign(truth_spec, [100], workers=1))
t0 = time.perf_counter()
list(run_campaign(truth_spec, list(range(n)), workers=1))
floor = (time.perf_counter() - t0) / n
print(
    f"the same flights in truth mode (JSBSim + truth record, compiled): {floor * 1000:.0f} ms a flight; "
    f"closed loop / truth {total / floor:.2f}"
)
