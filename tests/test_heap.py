"""sim.heap: a campaign worker keeps the memory one flight frees for the next.

Each check runs in a fresh interpreter (mallopt changes the whole process). The page faults are
the kernel's own count (getrusage's ru_minflt), the independent measure of touching fresh pages.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sim.campaign import CampaignSpec, fly_flight

REPO = Path(__file__).resolve().parent.parent

# A flight's pattern in small: ten 8 MB arrays made and freed, five times over. Freed all at once
# they leave more free space at the heap's top than glibc's trim threshold, so it hands the pages
# back and the next round touches fresh ones (about 4,700 faults a round here: the kernel maps
# several pages a fault).
_ROUNDS = """
import json, resource, sys
import numpy as np
sys.path.insert(0, {repo!r})
took = None
if {keep}:
    from sim.heap import keep_freed_memory
    took = keep_freed_memory()
faults = []
for _ in range(5):
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    blocks = [np.ones(1_000_000) for _ in range(10)]
    del blocks
    faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
print(json.dumps({{"took": took, "faults": faults}}))
"""


def _rounds(keep: bool) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", _ROUNDS.format(repo=str(REPO), keep=keep)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_later_rounds_touch_no_fresh_pages_once_freed_memory_is_kept():
    plain, kept = _rounds(False), _rounds(True)
    # without it, every round faults its 80 MB in afresh (the measure can fail)
    assert min(plain["faults"][1:]) > 1_000
    assert kept["took"] is True
    assert max(kept["faults"][1:]) < 100  # the first round's pages serve the later ones


def test_a_campaign_flight_is_the_same_with_freed_memory_kept():
    """The setting moves arrays, never their contents: a flight flown in a fresh process with it
    (what fly_flight does) gives the row of one flown with malloc as it was."""
    code = f"""
import json, sys
sys.path.insert(0, {str(REPO)!r})
import sim.campaign as campaign
campaign.keep_freed_memory = lambda: False
row = campaign.fly_flight(campaign.CampaignSpec.default(seed=3, with_oracle=False), 1)
row.pop("wall_time_s")
print(json.dumps(row))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    without = json.loads(done.stdout)
    spec = CampaignSpec.default(seed=3, with_oracle=False)
    fly_flight(spec, 0)  # a flight before it, so the row below is flown in reused memory
    row = fly_flight(spec, 1)
    row.pop("wall_time_s")
    assert without["status"] == "ok"
    assert json.loads(json.dumps(row)) == without
