"""A pressure-driven run on a rig session's time base: the one time-origin rule that `compare --simulate`,
`simulate --pressures` and the simulator node (pressure mode, time_origin first_sample) share, so that the
three give the same numbers on the same bag.

The rule: model time 0 is the first instant at which both chamber pressures are measured,
t0 = max(first rodless stamp, first rod stamp), and the run ends at the last such instant,
t1 = min(last rodless stamp, last rod stamp). The model starts in its initial state (at rest, the pressures at
t0) and its outputs are stamped t_model + t0. Starting at t = 0 instead would integrate the first t0 seconds
with the first pressures held, on no measured input.

The live run takes the same integration steps as the offline one: it advances softly (rkf45.Integrator.advance)
as the input arrives and once to the end, which gives exactly the samples of one advance to the end.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import DataError

# A sim bag's metadata (custom_data) key: "rig" = its stamps are on the time base of the rig session whose
# pressures drove it (simulate --pressures), so `compare --sim` needs no offset (its default is then 0, not auto)
TIME_BASE_KEY = "shell_manipulator_sim.time_base"
RIG_TIME_BASE = "rig"
PRESSURES_KEY = "shell_manipulator_sim.pressures"      # the bag whose pressures drove the run


def pressure_time_origin(first_rodless: float, first_rod: float) -> float:
    """Rig time of model time 0: the first instant at which both chamber pressures are measured."""
    return max(float(first_rodless), float(first_rod))


def pressure_span(p_a, p_b, where: str = "pressures") -> tuple[float, float]:
    """(t0, t1) of two pressure series (io.bags.Series): the span over which both are measured."""
    if not len(p_a) or not len(p_b):
        raise DataError(f"{where}: a chamber pressure has no samples")
    t0 = pressure_time_origin(p_a.t[0], p_b.t[0])
    t1 = min(float(p_a.t[-1]), float(p_b.t[-1]))
    if not t1 > t0:
        raise DataError(f"{where}: the two chamber pressures do not overlap in time (rodless "
                        f"{float(p_a.t[0]):.6f} .. {float(p_a.t[-1]):.6f} s, rod {float(p_b.t[0]):.6f} .. "
                        f"{float(p_b.t[-1]):.6f} s)")
    return t0, t1


@dataclass
class Replay:
    """A pressure-driven run: `result` on model time (0 .. duration), `t0` the rig time of model time 0."""

    result: object            # model.simulation.SimulationResult
    t0: float
    t1: float                 # the end of the measured input (rig time)
    inputs: object = None     # the model.simulation.PressureInput that drove it (model time)
    duration: float = 0.0     # the simulated span [s]

    @property
    def rig_time(self):
        """The output stamps on the rig's time base."""
        return self.result.t + self.t0


def replay_pressures(params, p_a, p_b, duration: float | None = None, output_rate: float | None = None,
                     where: str = "pressures") -> Replay:
    """Run the model driven by measured chamber pressures (rodless p_a, rod p_b: io.bags.Series, Pa) from
    t0 for `duration` s (default: to t1, the end of the input; longer is refused, since the model would run on
    held pressures). A parameter file's sensor-side extensions on the pressures are undone first (the physical
    pressures drive the model, refine.measurement.true_pressure_input)."""
    import math

    from ..model.simulation import simulate

    t0, t1 = pressure_span(p_a, p_b, where)
    span = t1 - t0
    if duration is None:
        duration = span
    elif not (duration > 0 and math.isfinite(duration)):
        raise DataError(f"{where}: duration {duration!r} s: must be > 0 and finite")
    elif duration > span + 1e-9:
        raise DataError(f"{where}: duration {duration:g} s is longer than the measured pressures "
                        f"({span:.6f} s from {t0:.6f} s)")
    inputs, t0, t1 = pressure_drive(params, p_a, p_b, where)
    duration = min(duration, span)
    return Replay(simulate(params, duration=duration, pressure_input=inputs, output_rate=output_rate),
                  t0, t1, inputs, duration)


def pressure_drive(params, p_a, p_b, where: str = "pressures"):
    """(PressureInput on model time, t0, t1): the measured pressures as the model's drive under the one
    time-origin rule (model time 0 at t0, where both are first measured; the input ends at t1), a parameter
    file's sensor-side extensions on the pressures undone."""
    from ..measure.transforms import true_pressure_input

    t0, t1 = pressure_span(p_a, p_b, where)
    return true_pressure_input(params, p_a, p_b, t0), t0, t1
