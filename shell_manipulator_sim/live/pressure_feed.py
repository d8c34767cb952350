"""The measured pressures of a pressure-driven live run on their way into the model: the checks that end a
run (stamps going back, a gap the model must not integrate across), the time origin (model.replay's rule),
the pairs held until the model starts at model time 0, and the model's input window."""
from __future__ import annotations

import math

import numpy as np

from .pairing import PressurePairing

PRESSURE_WINDOW = 8192         # input samples kept for the model (older ones lie behind its time)


def time_origin_for(first_rodless: float, first_rod: float, time_origin: float | None,
                    input_gap: float) -> tuple[float, bool]:
    """(rig time of model time 0, moved): where both pressures are first measured (time_origin None:
    first_sample, as compare --simulate), or the given `time_origin`, unless the first samples lie more than
    `input_gap` after it: then there (moved True), rather than integrating input that is missing."""
    from ..measure.replay import pressure_time_origin

    first = pressure_time_origin(first_rodless, first_rod)
    if time_origin is None:
        return first, False
    if first - time_origin > input_gap:
        return first, True
    return time_origin, False


def origin_note(first: float, time_origin: float | None, input_gap: float, moved: bool) -> tuple[str, str] | None:
    """(log level, text) on the origin a run took (None: the given time_origin, as asked)."""
    if time_origin is None:
        return "info", f"pressures from {first:.6f} s: model time 0 there (first_sample)"
    if moved:
        return "warning", (f"the first pressure samples are at {first:.6f} s, {first - time_origin:.6f} s after "
                           f"time_origin {time_origin:g} s (longer than input_gap {input_gap:g} s): the model "
                           f"starts at {first:.6f} s instead of integrating the missing input")
    return None


def extend_input(inputs, sim_t: float, t: np.ndarray, p_a: np.ndarray, p_b: np.ndarray,
                 window: int = PRESSURE_WINDOW):
    """The model's PressureInput with the pairs (t [model time], p_a, p_b) appended; past `window` samples
    only those from two before the model's time `sim_t` on are kept (no earlier one is interpolated again)."""
    from ..model.simulation import PressureInput

    if len(inputs) + t.size > window:
        keep = max(int(np.searchsorted(inputs.t, sim_t, side="right")) - 2, 0)
        inputs = PressureInput(inputs.t[keep:], inputs.p_A[keep:], inputs.p_B[keep:])
    inputs.extend(t, p_a, p_b)
    return inputs


class PressureFeed:
    """One run's pressure input: channel 'a' rodless, 'b' rod. Raw stamps (first and last per channel) decide
    the origin and the run's end; the pairs, on the true (sensor-corrected) stamps, are held in `pending`
    until the model can start."""

    def __init__(self) -> None:
        self.pairing = PressurePairing()
        self.clear()

    def clear(self) -> None:
        self.pairing.clear()
        self.first: dict[str, float | None] = {"a": None, "b": None}
        self.last = {"a": -math.inf, "b": -math.inf}
        self.pending = None
        self.end = -math.inf        # model time of the latest input sample the model has

    @property
    def started(self) -> bool:
        """Both pressures have a first sample (the origin and the pairs need both)."""
        return self.first["a"] is not None and self.first["b"] is not None

    def break_reason(self, channel: str, t: float, input_gap: float) -> tuple[str, bool] | None:
        """Why a sample at raw stamp `t` ends the run, and whether that is a gap; None when it continues."""
        last = self.last[channel]
        if t < last:
            return f"stamps went back ({last:.6f} -> {t:.6f} s)", False
        if last > -math.inf and t - last > input_gap:
            return (f"no samples from {last:.6f} to {t:.6f} s (a gap longer than input_gap {input_gap:g} s is "
                    f"not integrated across)"), True
        return None

    def accept(self, channel: str, t_raw: float, t_true: float, value_true: float) -> None:
        if self.first[channel] is None:
            self.first[channel] = t_raw
        self.last[channel] = t_raw
        self.pairing.add(channel, t_true, value_true)

    def hold(self, t_model: np.ndarray, p_a: np.ndarray, p_b: np.ndarray) -> None:
        """Pairs that arrived before the model exists."""
        from ..model.simulation import PressureInput

        if self.pending is None:
            self.pending = PressureInput(t_model, p_a, p_b)
        else:
            self.pending.extend(t_model, p_a, p_b)

    def ready(self, final: bool) -> bool:
        """The model can start: its initial pressures are those at model time 0, interpolated as offline once
        a sample at or after it is there (or the input has ended)."""
        return self.pending is not None and (self.pending.t[-1] >= 0.0 or final)

    def release(self):
        pending, self.pending = self.pending, None
        return pending
