"""The tick loop's wait: returns at the deadline, sleeping first unless told to spin throughout."""

from __future__ import annotations

import time

import pytest

from hw_adapter import clock
from hw_adapter.clock import TICK_CLOCKS, wait_until


@pytest.mark.parametrize("tick_clock", sorted(TICK_CLOCKS))
def test_a_wait_returns_at_its_deadline_not_before(tick_clock):
    for delay_s in (0.0, 1e-4, 2e-3):
        deadline = time.perf_counter() + delay_s
        assert wait_until(deadline, TICK_CLOCKS[tick_clock]) >= deadline


def test_the_spinning_clock_never_sleeps_and_the_default_sleeps_before_spinning(monkeypatch):
    sleeps = []
    # records the sleep instead (the wait then spins it)
    monkeypatch.setattr(clock.time, "sleep", sleeps.append)
    wait_until(time.perf_counter() + 3e-3, TICK_CLOCKS["spin"])
    assert sleeps == []
    wait_until(time.perf_counter() + 3e-3, TICK_CLOCKS["sleep-spin"])
    assert len(sleeps) == 1 and 2.5e-3 < sleeps[0] + clock.SPIN_S <= 3e-3
