"""Samples of two streams brought together in the order a live node receives them: the rodless and rod
pressures paired on one time base (the live form of PressureInput.from_series), and the leading run of
stamps that continues a stream without going back."""
from __future__ import annotations

import math

import numpy as np


class PressurePairing:
    """Rodless and rod pressure samples of two topics, paired on the rodless stamps with the rod pressure
    linearly interpolated (held before its first sample): the live form of PressureInput.from_series.

    A rodless sample is released once a rod sample at or after its stamp has arrived, so a released pair
    never depends on a rod sample still to come; `take(final=True)` releases the rest with the last rod
    pressure held, as np.interp does at the end of a recorded series."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self._a_t: list[float] = []
        self._a_v: list[float] = []
        self._b_t: list[float] = []
        self._b_v: list[float] = []
        self.last = {"a": -math.inf, "b": -math.inf}
        self.duplicates = 0

    def add(self, channel: str, t: float, value: float) -> bool:
        """Append a sample of channel 'a' (rodless) or 'b' (rod); False when its stamp goes back."""
        last = self.last[channel]
        if t < last:
            return False
        if t == last:
            self.duplicates += 1
            return True
        self.last[channel] = t
        if channel == "a":
            self._a_t.append(t)
            self._a_v.append(value)
        else:
            self._b_t.append(t)
            self._b_v.append(value)
        return True

    @property
    def pending(self) -> int:
        return len(self._a_t)

    def take(self, final: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not self._a_t or not self._b_t:
            empty = np.zeros(0)
            return empty, empty, empty
        n = len(self._a_t)
        if not final:
            limit = self._b_t[-1]
            while n and self._a_t[n - 1] > limit:
                n -= 1
            if not n:
                empty = np.zeros(0)
                return empty, empty, empty
        t = np.array(self._a_t[:n])
        p_a = np.array(self._a_v[:n])
        b_t, b_v = np.array(self._b_t), np.array(self._b_v)
        p_b = np.interp(t, b_t, b_v)
        del self._a_t[:n], self._a_v[:n]
        # keep the rod samples from the bracket of the last released stamp on (the next ones are later)
        keep = max(int(np.searchsorted(b_t, t[-1], side="right")) - 1, 0)
        del self._b_t[:keep], self._b_v[:keep]
        return t, p_a, p_b


def monotone_length(stamps: list, last: float, strict: bool) -> int:
    """How many leading stamps continue `last` without going back (strict: without repeating either)."""
    prev = last
    for i, t in enumerate(stamps):
        if t < prev or (strict and t == prev):
            return i
        prev = t
    return len(stamps)
