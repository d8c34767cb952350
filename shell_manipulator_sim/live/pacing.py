"""Time of a live run: how far a paced model may advance at a clock reading, in which chunks it advances
within a tick's budget of wall time, the /clock ticks it publishes, and the real-time factor it achieves."""
from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator


class Pacer:
    """Simulated time a run paced at `rate` may reach at a clock reading: rate * (now - origin).

    The origin is the clock reading at the run's start; a rate changed mid-run, or a clock that went back
    (a restarted /clock), moves it so that the run goes on from its current time as if it had always been
    paced so."""

    def __init__(self) -> None:
        self.origin_ns: int | None = None

    def start(self, now_ns: int) -> None:
        self.origin_ns = now_ns

    def clear(self) -> None:
        self.origin_ns = None

    def rebase(self, now_ns: int, sim_t: float, rate: float) -> None:
        """As if the whole run (now at `sim_t`) had been paced at `rate` (> 0)."""
        self.origin_ns = now_ns - int(round(sim_t / rate * 1e9))

    def target(self, now_ns: int, sim_t: float, rate: float) -> float:
        """Simulated time due at `now_ns` (a clock before the origin rebases the pace on `sim_t`)."""
        if now_ns < self.origin_ns:
            self.rebase(now_ns, sim_t, rate)
        return rate * (now_ns - self.origin_ns) * 1e-9


class ClockTicks:
    """The /clock stamps [ns] of a node that is its consumers' time source: one every `period_ns` from the
    run's origin, each published once the model has reached it."""

    def __init__(self, period_ns: int):
        self.period_ns = period_ns
        self.next_ns: int | None = None

    def start(self, origin_ns: int) -> None:
        self.next_ns = origin_ns

    def until(self, stamp_ns: int) -> list[int]:
        """The ticks due up to and including `stamp_ns` (none before start)."""
        if self.next_ns is None:
            return []
        ticks = []
        while self.next_ns <= stamp_ns:
            ticks.append(self.next_ns)
            self.next_ns += self.period_ns
        return ticks


class RealTimeFactor:
    """Simulated seconds per wall second since the previous reading (nan before a run advances)."""

    def __init__(self, wall: float = 0.0, sim_t: float = 0.0) -> None:
        self.mark = (wall, sim_t)
        self.value = math.nan

    def reset(self, wall: float, sim_t: float) -> None:
        self.mark = (wall, sim_t)

    def read(self, wall: float, sim_t: float, running: bool) -> float:
        mark_wall, mark_t = self.mark
        if running and wall > mark_wall:
            self.value = (sim_t - mark_t) / (wall - mark_wall)
        elif not running:
            self.value = math.nan
        self.mark = (wall, sim_t)
        return self.value



def chunk_targets(position: Callable[[], float], target: float, max_chunk: float, budget: float,
                  clock: Callable[[], float] = time.monotonic, until_stuck: bool = True) -> Iterator[float]:
    """The times to advance a model to, one chunk of at most `max_chunk` after its `position()` each, up to
    `target`, for at most `budget` s of `clock` (then the node's input callbacks and services get a turn).

    until_stuck: also end after the chunk that reaches `target`, or one that did not move the model (a soft
    advance stops short of its end by less than a step, so the last one may not move it)."""
    start = clock()
    while position() < target and clock() - start < budget:
        before = position()
        to = min(target, before + max_chunk)
        yield to
        if until_stuck and (to >= target or position() <= before):
            return
