"""The disturbance schedule (pkm_sim.disturbance): windows and ramps in integer nanoseconds."""
from __future__ import annotations

from pkm_sim.disturbance import Disturbance


def test_disturbance_schedule_in_integer_nanoseconds():
    step = Disturbance(1, (0.0, 0.0, 0.2), start_ns=100_000_000, duration_ns=200_000_000, ramp_ns=0)
    # like RunSpec.disturbance_at: active on [start, start + duration)
    assert [step.factor(t) for t in (99_999_999, 100_000_000, 299_999_999, 300_000_000)] == [0.0, 1.0, 1.0, 0.0]
    assert step.expired(300_000_000) and not step.expired(299_999_999)
    ramp = Disturbance(2, (1.0, 0.0, 0.0), start_ns=0, duration_ns=1_000, ramp_ns=100)
    assert [ramp.factor(t) for t in (0, 50, 100, 1_100, 1_150, 1_200)] == [0.0, 0.5, 1.0, 1.0, 0.5, 0.0]
    forever = Disturbance(3, (0.0, 1.0, 0.0), start_ns=10, duration_ns=None, ramp_ns=0)
    assert forever.factor(10**15) == 1.0 and not forever.expired(10**15) and forever.factor(9) == 0.0
