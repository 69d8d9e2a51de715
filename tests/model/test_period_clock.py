"""The realtime period clock of the simulator node (pkm_sim.period_clock), on given clock readings."""
from __future__ import annotations

from pkm_sim.period_clock import PeriodClock

MS = 1_000_000  # ns


def test_lateness_percentiles_by_hand():
    """100 periods, the k-th started k us late: median 50 us, p99 99 us, max 99 us."""
    c = PeriodClock()
    assert c.summary() == ""  # nothing ticked: no statistics
    c.start(MS, now_ns=0)
    for k in range(100):
        c.tick(MS, now_ns=(k + 1) * MS + k * 1_000)
    assert c.next_ns == 101 * MS and c.overruns == 0
    assert ("over the last 100 periods: median 0.050 ms, p99 0.099 ms, max 0.099 ms; 0 overruns; "
            "0 periods with zero efforts") in c.summary()


def test_a_stall_restarts_the_schedule_instead_of_bursting():
    """More than MAX_BEHIND periods behind (a stall of 20 ms at 1 ms): one overrun, next period from now."""
    c = PeriodClock()
    c.start(MS, now_ns=0)
    c.tick(MS, now_ns=MS)  # on time
    c.tick(MS, now_ns=22 * MS)  # scheduled at 2 ms, 20 ms late
    assert c.overruns == 1 and c.next_ns == 23 * MS
    c.tick(MS, now_ns=23 * MS)
    assert c.overruns == 1 and c.next_ns == 24 * MS
    c.zero_periods = 4
    assert c.summary().endswith("max 20.000 ms; 1 overruns; 4 periods with zero efforts")


def test_the_ring_keeps_the_last_periods():
    c = PeriodClock(size=2)
    c.start(MS, now_ns=0)
    for late in (5 * MS, 0, 0):  # the 5 ms one is overwritten by the third
        c.tick(MS, now_ns=c.next_ns + late)
    assert "over the last 2 periods" in c.summary() and "max 0.000 ms" in c.summary()
